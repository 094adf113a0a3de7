"""remos_sim: physics-aware two-person reaction synthesis.

ReMoS cascaded diffusion (body, then hands) synthesizes the reactor for a given actor; MuJoCo
humanoids track both persons under contact; the contact statistics guide sampling; USD exports
the scene for review. Every command-line verb is a thin layer over the functions exported here.

The light names (errors, skeletons, motion files, BVH) are imported at once; the rest (torch,
MuJoCo, Warp and pxr behind them) load on first use, so ``import remos_sim`` stays fast.
"""

from __future__ import annotations

import importlib
from typing import Any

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

# name -> module, loaded on first access (PEP 562)
_LAZY = {
    # synthetic data
    "SynthConfig": "remos_sim.synth", "generate_clip": "remos_sim.synth", "generate_dataset": "remos_sim.synth",
    # the model, sampling and guidance
    "ModelConfig": "remos_sim.nn", "build_model": "remos_sim.nn", "load_model": "remos_sim.nn",
    "save_model": "remos_sim.nn", "SampleConfig": "remos_sim.sampling", "Edit": "remos_sim.sampling",
    "synthesize": "remos_sim.sampling", "synthesize_clip": "remos_sim.sampling",
    "fit_to_model": "remos_sim.sampling", "guidance_terms": "remos_sim.guidance",
    "SpatialGuidance": "remos_sim.guidance", "ContactGuidanceConfig": "remos_sim.guidance.contact",
    # training and evaluation
    "TrainConfig": "remos_sim.train.trainer",  # and remos_sim.train.trainer.train (remos_sim.train is the package)
    "EvalConfig": "remos_sim.eval.evaluate", "evaluate_checkpoint": "remos_sim.eval.evaluate",
    "evaluate_pairs": "remos_sim.eval.evaluate",
    # physics
    "TrackConfig": "remos_sim.physics", "TrackResult": "remos_sim.physics", "track": "remos_sim.physics",
    "track_to_sim": "remos_sim.physics", "track_batch": "remos_sim.physics",
    # export
    "load_sim": "remos_sim.export", "export_usd": "remos_sim.export.usd", "render_preview": "remos_sim.export.render",
    "write_report": "remos_sim.export.report",
    # data sets and scenes
    "run_import": "remos_sim.datasets", "Scene": "remos_sim.scene", "load_scene": "remos_sim.scene",
    "run_scene": "remos_sim.pipeline",
}  # fmt: skip


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'remos_sim' has no attribute {name!r}")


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
    *_LAZY,
]
