"""The ReMoS network: attention blocks (CoST-XA, H-XA), the stage denoisers and the cascade."""

from remos_sim.nn.cascade import ReMoS, build_model, interaction_masks
from remos_sim.nn.checkpoint import load_model, read_config, save_model
from remos_sim.nn.config import DenoiserConfig, ModelConfig

__all__ = [
    "DenoiserConfig",
    "ModelConfig",
    "ReMoS",
    "build_model",
    "interaction_masks",
    "load_model",
    "read_config",
    "save_model",
]
