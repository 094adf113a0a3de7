"""Two-person motion: clips and files, BVH, normalization, interaction masks, data sets."""
