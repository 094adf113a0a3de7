"""The procedural two-person interaction generator (``smplh52`` with articulated fingers).

``generate_clip(family, seed, config)`` makes one :class:`~remos_sim.motion.clip.PairClip`
(``config.setup`` ``real``: both persons walk in, interact and part, :mod:`~remos_sim.synth.staging`;
``v4``: the generator of data/synth_v4, bit for bit);
``generate_dataset(out_dir, n_clips, ...)`` writes train/val/test splits from disjoint seed
ranges. A chained scene ``first+second`` (:data:`CHAINS`, :mod:`~remos_sim.synth.chain`) puts two
interactions into one clip of 7.5-8 s or more. Each clip's ``meta_json`` holds its family, seed,
per-person parameters and the planned contacts (docs/formats.md, "synthetic clips' meta_json").
"""

from remos_sim.synth.chain import CHAINS
from remos_sim.synth.generate import (
    FAMILIES,
    SPLIT_FRACTIONS,
    SPLIT_SEEDS,
    V4_FAMILIES,
    SynthConfig,
    check_families,
    generate_clip,
    generate_dataset,
    min_seconds,
    split_plan,
)

__all__ = [
    "CHAINS",
    "FAMILIES",
    "SPLIT_FRACTIONS",
    "SPLIT_SEEDS",
    "V4_FAMILIES",
    "SynthConfig",
    "check_families",
    "generate_clip",
    "generate_dataset",
    "min_seconds",
    "split_plan",
]
