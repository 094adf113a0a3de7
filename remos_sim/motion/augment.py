"""Augmentations: left/right mirroring and actor/reactor swap."""

from __future__ import annotations

from typing import Any

from remos_sim.motion.clip import PairClip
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
