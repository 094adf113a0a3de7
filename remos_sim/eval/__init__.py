"""Evaluation of reaction synthesis (Sec. 5.3): MPJPE/MPJVE, FID on the project's own motion features,
Diversity, Multimodality, trivial baselines, and the Table 2 layout."""
