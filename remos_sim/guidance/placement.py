"""Placement guidance: keep the reactor where the whole of the actor's motion says it stands.

A :class:`PlacementPlan` gives, for every frame of the clip, where the reactor's root should be: a target
on the floor and a spread about it along the actor's heading (forward) and across it (left), from the
placement predictor (:mod:`remos_sim.nn.placement`), which reads seconds of the actor where the body stage
reads one window. The term pulls a reactor whose root lies outside the spread back to its edge, moving the
whole body (a rigid horizontal translation of each frame: the reactor steps, it does not lean); inside the
spread the sample is left alone, so its diversity there is the model's.

Energy of one window, with d the root's offset from the target in the actor's heading frame and s the spread:
``G = 1/2 J sum_n sum_axis max(0, |d| - k s)^2`` over the J body joints' mean translation, so that an Eq. 11
step of scale gamma moves every joint by gamma times the excess: gamma is the share of the excess closed
per denoising step (a Gauss-Newton step, as contact seeking's).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import Tensor

from remos_sim.errors import InputError

PLACEMENT_GAMMA = 0.3  # the default share of the excess closed per denoising step


@dataclasses.dataclass(frozen=True)
class PlacementPlan:
    """Attributes:
      target_w: (N, 2) [m] where the reactor's root should be at each frame, in the world's floor plane.
      heading: (N,) [rad] the axes of the spread at each frame: the actor's heading (0 = +X).
      spread: (N, 2) [m] > 0, how far the root may stray from the target along (forward, left) of `heading`.
    """

    target_w: np.ndarray
    heading: np.ndarray
    spread: np.ndarray

    def __post_init__(self) -> None:
        t, h, s = (np.asarray(v, np.float64) for v in (self.target_w, self.heading, self.spread))
        n = len(t)
        if t.shape != (n, 2) or h.shape != (n,) or s.shape != (n, 2) or n == 0:
            raise InputError(f"placement plan: expected target (N, 2), heading (N,), spread (N, 2); got "
                             f"{t.shape}, {h.shape}, {s.shape}")
        if not (np.isfinite(t).all() and np.isfinite(h).all() and np.isfinite(s).all() and (s > 0).all()):
            raise InputError("placement plan: values must be finite and the spread positive")
        for name, v in (("target_w", t), ("heading", h), ("spread", s)):
            object.__setattr__(self, name, v)

    @property
    def num_frames(self) -> int:
        return len(self.heading)

    @classmethod
    def from_offsets(cls, actor_root_w: np.ndarray, heading: np.ndarray, offset: np.ndarray,
                     spread: np.ndarray) -> PlacementPlan:
        """The plan of (N, 2) `offset` [m] from the actor's (N, >=2) root, given along (forward, left) of its
        (N,) `heading` [rad] (what the placement predictor predicts), with its (N, 2) `spread` [m]."""
        c, s = np.cos(heading), np.sin(heading)
        o = np.asarray(offset, np.float64)
        world = np.stack([c * o[:, 0] - s * o[:, 1], s * o[:, 0] + c * o[:, 1]], axis=1)
        return cls(np.asarray(actor_root_w, np.float64)[:, :2] + world, heading, spread)

    def window(self, start: int, length: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Target (W, 2), heading (W,), spread (W, 2) and (W,) 0/1 validity of frames ``[start, start + W)``
        (frames past the plan's end: invalid)."""
        n = max(0, min(length, self.num_frames - start))
        valid = np.zeros(length)
        valid[:n] = 1.0
        pad = lambda v: np.concatenate([v[start : start + n], np.repeat(v[-1:], length - n, 0)])  # noqa: E731
        return pad(self.target_w), pad(self.heading), pad(self.spread), valid


@dataclasses.dataclass(frozen=True, kw_only=True)
class PlacementGuidance:
    """Attributes:
      plan: the clip's :class:`PlacementPlan`.
      gamma: the share of a frame's excess (the root's distance past the spread) closed per denoising step.
      spreads: k, the spreads the root may stray from the target before it is pulled.
    """

    plan: PlacementPlan
    gamma: float = PLACEMENT_GAMMA
    spreads: float = 1.0
    name: str = "placement"

    def objective(self, reactor_body: Tensor, ctx, t: Tensor) -> Tensor:
        W, J = reactor_body.shape[-3], reactor_body.shape[-2]
        f = lambda v: torch.as_tensor(v, dtype=reactor_body.dtype, device=reactor_body.device)  # noqa: E731
        target, heading, spread, valid = (f(v) for v in self.plan.window(ctx.start, W))
        if ctx.yaw is not None:  # the term's world is the real one turned by -yaw
            yaw = f(ctx.yaw)[..., None]  # (B or 1, 1)
            c, s = yaw.cos(), yaw.sin()
            target = torch.stack([c * target[:, 0] + s * target[:, 1], -s * target[:, 0] + c * target[:, 1]], -1)
            heading = heading - yaw
        xy = reactor_body[..., :2]  # (B, W, J, 2)
        centre = xy.mean(-2)
        root = centre + (xy[..., 0, :] - centre).detach() + ctx.root_w[..., :2]  # moves with the whole body
        d = root - target  # (B, W, 2)
        c, s = heading.cos(), heading.sin()
        local = torch.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], -1)
        excess = torch.relu(local.abs() - self.spreads * spread)
        return 0.5 * J * (valid[:, None] * excess**2).sum()
