"""The training losses of ReMoS: L_c, the reaction loss L_r (Eq. 9) and the kinematic loss L_k (Eq. 10).

All terms are computed on reactor joints in the normalized frame of Sec. 5.1 in metres (actor root at
the origin; the model's standardized output is de-standardized first), so the paper's weights apply
to metric quantities. Definitions (each a mean, so the value does not grow with N, J or the batch):

- ``L_c`` (Sec. 3.3): mean over (b, n, j) of ``||x - x_hat||^2`` on the model's own coordinates (fingers
  relative to their wrist) [m^2]. The paper writes ``||X - X^(0)||_2``; we use its square, the usual
  "simple" diffusion loss, whose gradient does not blow up near zero error.
- ``L_r`` (Eq. 9): mean over (b, n, j) of ``exp(-d) * |d - d_hat|`` with ``d = ||x_nj - y_nj||`` the
  ground-truth distance [m] between the reactor's and the actor's joint j (fingers as absolute
  positions), ``d_hat`` the same for the synthesized reactor; exp(-d) with d in metres.
- ``L_vel`` (A.1), ``L_acc`` (A.2): mean over (b, n, j) of the squared error of first / second
  differences over frames [m^2 per frame^2].
- ``L_bone`` (A.3): mean over (b, n, bone) of the squared bone-length error [m^2].
- ``L_foot`` (A.4): mean over (b, n, toe) of ``||x_hat_w[n+1] - x_hat_w[n]||^2 * c_n`` in the world
  frame, with ``c_n = 1`` where the synthesized toe is below ``contact_height`` (detached indicator).

``L = lambda_c L_c + lambda_r L_r + lambda_k (lambda_v L_vel + lambda_a L_acc + lambda_b L_bone +
lambda_f L_foot)`` (Eq. 8, Eq. 10), with L_foot switched on only after a set step.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import torch

from remos_sim.motion.normalize import fingers_from_wrist
from remos_sim.skeleton import Skeleton


@dataclasses.dataclass(frozen=True, kw_only=True)
class LossWeights:
    """Weights of Eq. 8 and Eq. 10; defaults are the paper's (Sec. 5.1).

    Attributes:
      c, r, k: lambda_c, lambda_r, lambda_k of Eq. 8.
      v, a, b, f: lambda_v, lambda_a, lambda_b, lambda_f of Eq. 10.
      contact_height: [m] a synthesized toe below this world height counts as in ground contact (A.4).
    """

    c: float = 10.0
    r: float = 10.0
    k: float = 1.0
    v: float = 10.0
    a: float = 1.0
    b: float = 1.0
    f: float = 20.0
    contact_height: float = 0.05

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def reconstruction_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """L_c: mean squared joint error [m^2] of (..., N, K, 3) tensors."""
    return ((pred - target) ** 2).sum(-1).mean()


def reaction_loss(pred: torch.Tensor, target: torch.Tensor, actor: torch.Tensor) -> torch.Tensor:
    """L_r, Eq. 9, on absolute joint positions (..., N, K, 3) [m] of reactor (pred, target) and actor."""
    d = torch.linalg.vector_norm(target - actor, dim=-1)  # (..., N, K) ground truth
    d_hat = torch.linalg.vector_norm(pred - actor, dim=-1)
    return (torch.exp(-d) * (d - d_hat).abs()).mean()


def velocity_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """L_vel, Eq. A.1: mean squared error of the per-frame displacement of (..., N, K, 3) [m^2]."""
    dp, dt = pred.diff(dim=-3), target.diff(dim=-3)
    return ((dp - dt) ** 2).sum(-1).mean()


def acceleration_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """L_acc, Eq. A.2: mean squared error of the second difference over frames of (..., N, K, 3) [m^2]."""
    ap, at = pred.diff(n=2, dim=-3), target.diff(n=2, dim=-3)
    return ((ap - at) ** 2).sum(-1).mean()


def bone_lengths(x: torch.Tensor, bones: torch.Tensor) -> torch.Tensor:
    """(..., N, K_bones) lengths [m] of the (parent, child) index pairs `bones` (K_bones, 2) of x (..., N, J, 3)."""
    return torch.linalg.vector_norm(x[..., bones[:, 1], :] - x[..., bones[:, 0], :], dim=-1)


def bone_loss(pred: torch.Tensor, target: torch.Tensor, bones: torch.Tensor) -> torch.Tensor:
    """L_bone, Eq. A.3: mean squared bone-length error [m^2] of full-skeleton (..., N, J, 3) positions."""
    if bones.numel() == 0:
        return pred.new_zeros(())
    return ((bone_lengths(pred, bones) - bone_lengths(target, bones)) ** 2).mean()


def foot_loss(pred_w: torch.Tensor, toes: Sequence[int], contact_height: float) -> torch.Tensor:
    """L_foot, Eq. A.4: squared world displacement [m^2] of synthesized toes (..., N, J, 3) in ground contact.

    The contact indicator of frame n is whether the synthesized toe is below `contact_height` at frame
    n (Z up, ground at z = 0); it is detached (a binary indicator has no gradient).
    """
    if len(toes) == 0:
        return pred_w.new_zeros(())
    feet = pred_w[..., list(toes), :]  # (..., N, 2, 3)
    contact = (feet[..., :-1, :, 2] < contact_height).detach().to(feet.dtype)  # (..., N-1, 2)
    return ((feet.diff(dim=-3) ** 2).sum(-1) * contact).mean()


def stage_losses(
    pred_n: torch.Tensor,
    target_n: torch.Tensor,
    actor_n: torch.Tensor,
    root_w: torch.Tensor,
    skeleton: Skeleton,
    joints: Sequence[int] | np.ndarray,
    *,
    weights: LossWeights,
    foot_on: bool,
) -> dict[str, torch.Tensor]:
    """The weighted loss of Eq. 8 for one stage (body, hands, or all joints), and its terms.

    Args:
      pred_n: (B, N, J, 3) synthesized reactor in the normalized frame [m] (fingers relative to their
        wrist); joints outside `joints` must hold the ground truth (the stage did not make them).
      target_n: (B, N, J, 3) ground-truth reactor, same frame.
      actor_n: (B, N, J, 3) actor, same frame.
      root_w: (B, N, 3) the actor's world root [m] (undoes the normalization for the foot term).
      skeleton: the skeleton of the J joints.
      joints: the stage's joint indices (body indices, hand indices, or all).
      weights: the lambdas of Eq. 8 and Eq. 10.
      foot_on: whether L_foot is switched on yet.

    Returns:
      ``loss`` (the weighted total) and the unweighted terms ``L_c, L_r, L_vel, L_acc, L_bone, L_foot``.
    """
    idx = torch.as_tensor(np.asarray(joints), dtype=torch.long, device=pred_n.device)
    in_stage = np.zeros(skeleton.num_joints, dtype=bool)
    in_stage[np.asarray(joints)] = True
    p_abs = fingers_from_wrist(pred_n, skeleton)  # absolute positions relative to the actor root
    t_abs = fingers_from_wrist(target_n, skeleton)
    a_abs = fingers_from_wrist(actor_n, skeleton)
    p, t, a = p_abs[..., idx, :], t_abs[..., idx, :], a_abs[..., idx, :]
    bones = torch.as_tensor(skeleton.bones[in_stage[skeleton.bones[:, 1]]], device=pred_n.device)
    toes = [j for j in skeleton.toes if in_stage[j]]

    terms = {
        "L_c": reconstruction_loss(pred_n[..., idx, :], target_n[..., idx, :]),
        "L_r": reaction_loss(p, t, a),
        "L_vel": velocity_loss(p, t),
        "L_acc": acceleration_loss(p, t),
        "L_bone": bone_loss(p_abs, t_abs, bones),
        "L_foot": foot_loss(p_abs + root_w[..., None, :], toes, weights.contact_height),
    }
    w = weights
    l_k = w.v * terms["L_vel"] + w.a * terms["L_acc"] + w.b * terms["L_bone"]
    if foot_on:
        l_k = l_k + w.f * terms["L_foot"]
    loss = w.c * terms["L_c"] + w.r * terms["L_r"] + w.k * l_k
    return {"loss": loss, **terms}
