"""Diffusion math, free of any network: the schedule, samplers, the guidance hook and editing masks."""

from remos_sim.diffusion.editing import Known, combine, frame_mask, joint_mask
from remos_sim.diffusion.guidance import GradientGuidance, Hook, apply_hooks
from remos_sim.diffusion.samplers import SamplerConfig, regress, sample, timesteps
from remos_sim.diffusion.schedule import NoiseSchedule, ScheduleConfig

__all__ = [
    "GradientGuidance",
    "Hook",
    "Known",
    "NoiseSchedule",
    "SamplerConfig",
    "ScheduleConfig",
    "apply_hooks",
    "combine",
    "frame_mask",
    "joint_mask",
    "regress",
    "sample",
    "timesteps",
]
