"""The ReMoS cascade (Sec. 3.2, Eq. 3-5): the body stage, then the hand stage conditioned on the body.

Coordinates are the normalized ones of Sec. 5.1 in metres (actor root at the origin at every frame,
fingers relative to their own wrist). The model holds per-joint standardization buffers ``mean`` and
``std`` (J, 3), set by the trainer from the training set; every forward function works in the
standardized space z = (x - mean) / std, where the diffusion runs.

Variants (the ablations are flags of this one model):
  - ``cascade=False``: one stage over all J joints (``denoise_joint``); no hand masks.
  - ``diffusion=False``: the same stages called with t = 0 and z_t = 0 as direct regressors.
  - a skeleton without finger joints (body-only data): the body stage only.

With ``ModelConfig.context > 0`` the body stage (or the single stage without the cascade) also sees the
actor's context around the window (nn.context), passed as ``context=(joints, inside)``: (B, C, J_part, 3)
standardized joints of the stage's part in the window's frame and (B, C) bool.
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import Tensor, nn

from remos_sim.motion.masks import finger_mask, hand_interaction
from remos_sim.nn.config import ModelConfig
from remos_sim.nn.context import context_offsets
from remos_sim.nn.denoiser import StageDenoiser
from remos_sim.skeleton import Skeleton

Part = Literal["all", "body", "hands"]


def interaction_masks(
    actor_n: Tensor, reactor_n: Tensor, skeleton: Skeleton, threshold: float
) -> tuple[Tensor, Tensor]:
    """The binary hand-interaction masks 1_{H_A}(Y_B) and 1_{H_R}(X_B) of Eq. 4.

    Args:
      actor_n, reactor_n: (..., N, J, 3) or body-only (..., N, J_B, 3) normalized joints [m]
        (de-standardized; only the body joints are read).
      threshold: [m] wrist-to-the-other's-nearest-body-joint distance below which a hand interacts.
    Returns:
      (mask_actor, mask_reactor), each (..., N, J_H) bool, one entry per finger joint.
    """
    hands_a = hand_interaction(actor_n, reactor_n, skeleton, threshold)  # (..., N, 2)
    hands_r = hand_interaction(reactor_n, actor_n, skeleton, threshold)
    return finger_mask(hands_a, skeleton), finger_mask(hands_r, skeleton)


class ReMoS(nn.Module):
    """The cascaded denoiser. Build with :func:`build_model`."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        self.skeleton = config.resolve_skeleton()
        sk = self.skeleton
        J = sk.num_joints
        self.register_buffer("body_idx", torch.as_tensor(sk.body_indices, dtype=torch.long), persistent=False)
        self.register_buffer("hand_idx", torch.as_tensor(sk.hand_indices, dtype=torch.long), persistent=False)
        self.register_buffer("mean", torch.zeros(J, 3))
        self.register_buffer("std", torch.ones(J, 3))
        self.body: StageDenoiser | None = None
        self.hands: StageDenoiser | None = None
        self.joint: StageDenoiser | None = None
        ctx = None
        if config.context:
            ctx = torch.as_tensor(context_offsets(config.window, config.context, config.context_stride))
        if config.cascade:
            self.body = StageDenoiser(config.body, len(sk.body_indices), context_frames=ctx)
            if self.has_hands:
                self.hands = StageDenoiser(config.hands, len(sk.hand_indices), masked=True,
                                           cond_joints=len(sk.body_indices))
        else:
            self.joint = StageDenoiser(config.body, J, context_frames=ctx)

    # Sizes and parts -----------------------------------------------------------------------

    @property
    def has_hands(self) -> bool:
        return self.skeleton.has_hands

    @property
    def window(self) -> int:
        return self.config.window

    def _part(self, part: Part) -> slice | Tensor:
        return {"all": slice(None), "body": self.body_idx, "hands": self.hand_idx}[part]

    # Standardization -----------------------------------------------------------------------

    @torch.no_grad()
    def set_standardization(self, mean: Tensor, std: Tensor, *, min_std: float = 1e-3) -> None:
        """Sets the (J, 3) per-joint mean [m] and standard deviation [m] of normalized joints.

        `std` is clamped below at `min_std` so constant coordinates (the actor's root) stay finite.
        """
        mean = torch.as_tensor(mean, dtype=torch.float32)
        std = torch.as_tensor(std, dtype=torch.float32)
        if mean.shape != self.mean.shape or std.shape != self.std.shape:
            raise ValueError(f"mean and std must be {tuple(self.mean.shape)}, got {tuple(mean.shape)}, "
                             f"{tuple(std.shape)}")
        if not (torch.isfinite(mean).all() and torch.isfinite(std).all()):
            raise ValueError("mean and std must be finite")
        self.mean.copy_(mean)
        self.std.copy_(std.clamp_min(min_std))

    def standardize(self, x: Tensor, part: Part = "all") -> Tensor:
        """(..., J_part, 3) normalized joints [m] -> standardized z."""
        p = self._part(part)
        return (x - self.mean[p]) / self.std[p]

    def destandardize(self, z: Tensor, part: Part = "all") -> Tensor:
        """(..., J_part, 3) standardized z -> normalized joints [m]."""
        p = self._part(part)
        return z * self.std[p] + self.mean[p]

    # Forward functions (standardized space) ------------------------------------------------

    def _stage(self, name: str) -> StageDenoiser:
        stage = getattr(self, name)
        if stage is None:
            raise RuntimeError(f"this model has no {name} stage (cascade={self.config.cascade}, "
                               f"hands={self.has_hands})")
        return stage

    @property
    def uses_context(self) -> bool:
        """True where the body (or joint) stage needs the actor's context (``ModelConfig.context > 0``)."""
        return self.config.context > 0

    def denoise_body(self, z_t: Tensor, t: Tensor, actor_body: Tensor, *, memory=None,
                     context: tuple[Tensor, Tensor] | None = None) -> Tensor:
        """Eq. 3: (B, N, J_B, 3) noisy reactor body, (B,) steps, (B, N, J_B, 3) actor body -> z0."""
        return self._stage("body")(z_t, t, actor_body, memory=memory, context=context)

    def denoise_hands(
        self,
        z_t: Tensor,
        t: Tensor,
        actor_hands: Tensor,
        reactor_body: Tensor,
        mask_actor: Tensor,
        mask_reactor: Tensor,
        *,
        memory: Tensor | None = None,
    ) -> Tensor:
        """Eq. 4: (B, N, J_H, 3) noisy reactor fingers, conditioned on the actor's fingers (B, N, J_H, 3),
        the reactor's (generated) body (B, N, J_B, 3) and the masks (B, N, J_H) bool -> z0."""
        return self._stage("hands")(
            z_t, t, actor_hands, memory=memory, cond=reactor_body, masks=(mask_reactor, mask_actor)
        )

    def denoise_joint(self, z_t: Tensor, t: Tensor, actor: Tensor, *, memory=None,
                      context: tuple[Tensor, Tensor] | None = None) -> Tensor:
        """``no-cascade``: (B, N, J, 3) all joints at once -> z0."""
        return self._stage("joint")(z_t, t, actor, memory=memory, context=context)

    def encode_actor(self, stage: Literal["body", "hands", "joint"], actor_part: Tensor,
                     context: tuple[Tensor, Tensor] | None = None):
        """The actor memory of one stage (does not depend on t; samplers compute it once); `context` for a
        stage with context tokens (see the module docstring)."""
        return self._stage(stage).encode(actor_part, context)

    def masks(self, actor_n: Tensor, reactor_n: Tensor) -> tuple[Tensor, Tensor]:
        """(mask_actor, mask_reactor) (..., N, J_H) from normalized joints [m] (see interaction_masks)."""
        return interaction_masks(actor_n, reactor_n, self.skeleton, self.config.mask_threshold)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())


def build_model(config: ModelConfig) -> ReMoS:
    """A freshly initialized ReMoS for `config` (standardization: mean 0, std 1)."""
    return ReMoS(config)
