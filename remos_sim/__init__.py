"""remos_sim: physics-aware two-person reaction synthesis.

ReMoS cascaded diffusion (body, then hands) synthesizes the reactor for a given actor; MuJoCo
humanoids track both persons under contact; the contact statistics guide sampling; USD exports
the scene for review. Every command-line verb is a thin layer over the functions exported here.
"""

__version__ = "0.1.0"

from remos_sim.errors import (  # noqa: E402
    CheckpointError,
    InputError,
    OutputExistsError,
    RemosError,
    SimulationError,
    SkeletonError,
)
from remos_sim.motion.bvh import BvhHierarchy, BvhMotion, bvh_positions, read_bvh, write_bvh  # noqa: E402
from remos_sim.motion.clip import PairClip, load_pair, save_pair  # noqa: E402
from remos_sim.motion.convert import ConvertConfig, convert_bvh  # noqa: E402
from remos_sim.skeleton import CMU31, SMPLH22, SMPLH52, Skeleton, get_skeleton  # noqa: E402

__all__ = [
    "__version__",
    "CheckpointError",
    "InputError",
    "OutputExistsError",
    "RemosError",
    "SimulationError",
    "SkeletonError",
    "BvhHierarchy",
    "BvhMotion",
    "bvh_positions",
    "read_bvh",
    "write_bvh",
    "ConvertConfig",
    "convert_bvh",
    "PairClip",
    "load_pair",
    "save_pair",
    "Skeleton",
    "get_skeleton",
    "CMU31",
    "SMPLH22",
    "SMPLH52",
]
