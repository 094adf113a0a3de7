"""Augmentations: left/right mirroring, actor/reactor swap and posture jitter."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from remos_sim.motion.clip import PairClip
from remos_sim.motion.normalize import heading_axes, hip_joints
from remos_sim.skeleton import Skeleton


def mirror_joints(x: Any, skeleton: Skeleton) -> Any:
    """(..., J, 3) joints reflected in the world's x = 0 plane, left and right joints exchanged.

    Reflection keeps Z up and the ground; mirroring twice is the identity.
    """
    out = x[..., list(skeleton.mirror), :]
    out = out.clone() if hasattr(out, "clone") else out.copy()
    out[..., 0] = -out[..., 0]
    return out


def mirror_clip(clip: PairClip) -> PairClip:
    """Both persons (and any samples) mirrored; derived simulation keys are dropped as stale."""
    m = lambda x: None if x is None else mirror_joints(x, clip.skeleton)  # noqa: E731
    return PairClip(
        actor=m(clip.actor),
        skeleton=clip.skeleton,
        fps=clip.fps,
        body_only=clip.body_only,
        reactor=m(clip.reactor),
        reactor_samples=m(clip.reactor_samples),
        meta={**clip.meta, "mirrored": not clip.meta.get("mirrored", False)},
    )


def swap_roles(clip: PairClip) -> PairClip:
    """The reactor as actor and the actor as reactor (samples and simulation keys are dropped)."""
    if clip.reactor is None:
        from remos_sim.errors import InputError

        raise InputError("cannot swap actor and reactor of an actor-only clip")
    return PairClip(
        actor=clip.reactor,
        skeleton=clip.skeleton,
        fps=clip.fps,
        body_only=clip.body_only,
        reactor=clip.actor,
        meta={**clip.meta, "swapped": not clip.meta.get("swapped", False)},
    )


@dataclasses.dataclass(frozen=True)
class PostureJitter:
    """Ranges of :func:`jitter_posture`'s per-clip draws (uniform), for the postures and joint conventions
    real capture shows and the generator's bodies do not (an upright, rigid torso over a root at the hip
    centre, the same for every body).

    Attributes:
      pitch_deg: (low, high) forward lean of the upper body [deg] (positive: the head forward).
      roll_deg: (low, high) sideways lean [deg] (positive: toward the person's right).
      root_forward_m: (low, high) root joint offset along the facing direction [m] (a skeleton whose root
        marker sits behind or ahead of the hip centre, as a BVH conversion's does).
      root_up_m: (low, high) root joint offset up [m].
    """

    pitch_deg: tuple[float, float] = (-5.0, 15.0)
    roll_deg: tuple[float, float] = (-6.0, 6.0)
    root_forward_m: tuple[float, float] = (-0.06, 0.06)
    root_up_m: tuple[float, float] = (-0.04, 0.04)

    def draw(self, rng: np.random.Generator) -> dict[str, float]:
        """One clip's values, keyword arguments of :func:`jitter_posture`."""
        return {"pitch_deg": float(rng.uniform(*self.pitch_deg)), "roll_deg": float(rng.uniform(*self.roll_deg)),
                "root_forward_m": float(rng.uniform(*self.root_forward_m)),
                "root_up_m": float(rng.uniform(*self.root_up_m))}


def upper_body_joints(skeleton: Skeleton) -> np.ndarray:
    """(K,) int: the joints carried by the spine, every descendant of the root's children but the hips."""
    hips = set(hip_joints(skeleton))
    parents = skeleton.parents
    inside = np.zeros(skeleton.num_joints, bool)
    for j in range(1, skeleton.num_joints):  # parents precede children
        inside[j] = (parents[j] == 0 and j not in hips) or (parents[j] > 0 and inside[parents[j]])
    return np.flatnonzero(inside)


def jitter_posture(x_w: np.ndarray, skeleton: Skeleton, *, pitch_deg: float = 0.0, roll_deg: float = 0.0,
                   root_forward_m: float = 0.0, root_up_m: float = 0.0) -> np.ndarray:
    """(N, J, 3) world joints [m] with the upper body leaned and the root joint moved, frame by frame in the
    person's own heading frame (its hip line).

    The upper body (:func:`upper_body_joints`) turns rigidly about the root joint: by `pitch_deg` about the
    hip line (the head forward), then by `roll_deg` about the facing direction. Then the root joint alone
    moves `root_forward_m` along the facing direction and `root_up_m` up; the hips, legs and feet stay,
    so the contact with the ground does not change. Bone lengths inside the upper body and from the root
    to it are kept (the root's bones change by the root offset only). All zero: the input (a copy).
    """
    x = np.array(x_w, dtype=np.float64)
    side, fwd = heading_axes(x, skeleton)  # (N, 3) toward the left, (N, 3) the facing
    upper = upper_body_joints(skeleton)
    root = x[:, :1]
    rel = x[:, upper] - root
    for axis, angle in ((side, np.radians(pitch_deg)), (fwd, np.radians(roll_deg))):
        if angle:  # Rodrigues: v cos + (k x v) sin + k (k . v)(1 - cos)
            k = axis[:, None]
            rel = (rel * np.cos(angle) + np.cross(k, rel) * np.sin(angle)
                   + k * np.sum(k * rel, -1, keepdims=True) * (1.0 - np.cos(angle)))
    x[:, upper] = root + rel
    x[:, 0] += fwd * root_forward_m + np.array([0.0, 0.0, root_up_m])
    return x.astype(np.asarray(x_w).dtype, copy=False)
