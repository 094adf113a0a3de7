"""Guidance terms for sampling (Eq. 11): objectives on the reactor's body that nudge each X^(0).

A term has a ``name``, a scale ``gamma`` and ``objective(reactor_body, ctx, t) -> scalar``, where
`reactor_body` is the (B, W, J_B, 3) X_B^(0) estimate of one window in normalized coordinates [m]
(Sec. 5.1: the actor's root at the origin at every frame) and `ctx` the window's actor and frame.
Optional: ``reset()``, called at the start of every sampling run, and ``observe(clip)`` with the whole
clip's estimate (:class:`ClipEstimate`) before each fused step's window objectives.
:func:`remos_sim.sampling.synthesize` turns terms into the sampler's hook, stepping in these
coordinates as Eq. 11 does: X_B^(0) <- X_B^(0) - gamma * grad G. The paper's spatial guidance lives in
``spatial.py``; the contact-feedback guidance plugs in the same way (``contact.py``).
"""

from __future__ import annotations

import dataclasses
from typing import Protocol, runtime_checkable

from torch import Tensor

from remos_sim.skeleton import Skeleton


@dataclasses.dataclass(frozen=True)
class GuidanceContext:
    """What a term may read about the window being sampled.

    Attributes:
      actor: (B, W, J, 3) the actor's normalized joints [m] (fingers relative to their wrist).
      root_w: (B, W, 3) the actor's root in the world frame [m]; world joints are normalized + root_w
        (body joints; fingers also need their wrist added). For checkpoints with ``face_actor`` this
        "world" is turned about Z by the actor's facing: the floor is still z = 0 and every distance,
        height and contact is the same.
      skeleton: the skeleton of both persons.
      start: the window's first frame in the clip.
      fps: frames per second of the clip [1/s].
      yaw: () the turn about Z of this window's frame [rad]: the term's "world" above is the real world
        turned by ``-yaw`` (:func:`remos_sim.motion.normalize.rotate_z`); None: not turned.
    """

    actor: Tensor
    root_w: Tensor
    skeleton: Skeleton
    start: int
    fps: float
    yaw: Tensor | None = None


@dataclasses.dataclass(frozen=True)
class ClipEstimate:
    """The whole clip's current X^(0) estimate, for terms that look at more than one window.

    In fused sampling (``SampleConfig.windows = "fuse"``) every window is denoised at once; before the
    window objectives of a step, terms with ``observe(clip)`` see the windows' estimates averaged in
    the world frame (before this step's guidance). Chained sampling has no whole-clip estimate and
    calls no ``observe``.

    Attributes:
      reactor_w: (S, N, J, 3) the reactor samples' world joints [m] (all joints of the skeleton).
      actor_w: (N, J, 3) the actor's world joints [m].
      skeleton: the skeleton of both.
      fps: frames per second [1/s].
      t: the denoising step.
      stage: the stage being denoised: ``body``, ``hands`` (the body is then fixed) or ``all``.
    """

    reactor_w: Tensor
    actor_w: Tensor
    skeleton: Skeleton
    fps: float
    t: int
    stage: str


@runtime_checkable
class GuidanceTerm(Protocol):
    name: str
    gamma: float

    def objective(self, reactor_body: Tensor, ctx: GuidanceContext, t: Tensor) -> Tensor:
        """A differentiable scalar G of the (B, W, J_B, 3) reactor body estimate [m]."""
        ...


from remos_sim.guidance.placement import PLACEMENT_GAMMA  # noqa: E402
from remos_sim.guidance.spatial import SpatialGuidance  # noqa: E402

GUIDANCE_CHOICES = ("none", "spatial", "contact", "all")


def guidance_terms(kind: str, *, mask_threshold: float, gamma: float = 1e-3, contact=None,
                   plan=None, placement=None, placement_gamma: float = PLACEMENT_GAMMA) -> list[GuidanceTerm]:
    """The terms of a ``--guidance`` choice: none, spatial (Sec. 3.4), contact (feedback from MuJoCo), or
    all (spatial and contact). `contact` is a ``ContactGuidanceConfig`` (default settings where None);
    `plan` a ``seek.TouchPlan`` over the clip's frames, which turns on contact seeking; `placement` a
    ``placement.PlacementPlan`` over the clip's frames, which adds the placement guidance (scale
    `placement_gamma`: the share of the excess closed per step) to any choice."""
    if kind not in GUIDANCE_CHOICES:
        from remos_sim.errors import InputError

        raise InputError(f"guidance must be one of {', '.join(GUIDANCE_CHOICES)}, got {kind!r}")
    terms: list[GuidanceTerm] = []
    if kind in ("spatial", "all") and gamma > 0:
        terms.append(SpatialGuidance(gamma=gamma, threshold=mask_threshold))
    if kind in ("contact", "all"):
        from remos_sim.guidance.contact import ContactGuidanceConfig, contact_terms

        terms += contact_terms(contact or ContactGuidanceConfig(mask_threshold=mask_threshold), plan=plan)
    if placement is not None:
        from remos_sim.guidance.placement import PlacementGuidance

        terms.insert(0, PlacementGuidance(plan=placement, gamma=placement_gamma))
    return terms


__all__ = ["GUIDANCE_CHOICES", "ClipEstimate", "GuidanceContext", "GuidanceTerm", "SpatialGuidance", "guidance_terms"]
