"""The paper's inference-time spatial guidance (Sec. 3.4, Eq. 11).

G pulls the arm joints of the reactor's interacting hands towards those of the actor's interacting
hands. The interaction masks 1_{H_A} (actor) and 1_{H_R} (reactor) of Eq. 4 pick, per frame, which
hands interact. Reading of "the arm joints of the corresponding sides": each interacting reactor hand
is paired with the interacting actor hand whose wrist is nearest to it (face to face, the reactor's
right hand meets the actor's left one, so pairing equal names would pull hands apart), and the
distance between the paired arm joints (by default the wrists only: pulling elbows or shoulders
onto the partner's would make the bodies interpenetrate) is minimized. G is a sum over frames and
pairs of Euclidean distances [m], so each Eq. 11 step moves a guided joint by at most gamma metres.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import Tensor

from remos_sim.motion.masks import DEFAULT_THRESHOLD, hand_interaction
from remos_sim.skeleton import Skeleton


def arm_chain(skeleton: Skeleton, side: int, depth: int) -> list[int]:
    """Joint indices wrist, elbow, shoulder, ... (the first `depth` of them) of one side (0 left, 1 right)."""
    out = [int(skeleton.wrists[side])]
    while len(out) < depth and skeleton.parents[out[-1]] >= 0:
        out.append(int(skeleton.parents[out[-1]]))
    return out


@dataclasses.dataclass(frozen=True, kw_only=True)
class SpatialGuidance:
    """Attributes:
      gamma: the guidance scale of Eq. 11 (paper: 1e-3).
      threshold: [m] the interaction-mask threshold (Eq. 4).
      depth: arm joints per side from the wrist up (1: wrist; 2: wrist and elbow; 3: and shoulder).
    """

    gamma: float = 1e-3
    threshold: float = DEFAULT_THRESHOLD
    depth: int = 1
    name: str = "spatial"

    def pairs(self, reactor: Tensor, actor: Tensor, skeleton: Skeleton) -> tuple[Tensor, Tensor]:
        """Per frame, which actor hand each reactor hand is pulled to.

        Args:
          reactor, actor: (B, W, >=J_B, 3) normalized joints [m] (body joints first).
        Returns:
          active (B, W, 2) bool for reactor hands (left, right); partner (B, W, 2) long actor side.
        """
        with torch.no_grad():
            m_r = hand_interaction(reactor, actor, skeleton, self.threshold)  # 1_{H_R}: (B, W, 2)
            m_a = hand_interaction(actor, reactor, skeleton, self.threshold)  # 1_{H_A}
            wr = reactor[..., list(skeleton.wrists), :]
            wa = actor[..., list(skeleton.wrists), :]
            d = torch.linalg.vector_norm(wr[..., :, None, :] - wa[..., None, :, :], dim=-1)  # (B, W, 2r, 2a)
            d = d.masked_fill(~m_a[..., None, :], float("inf"))
            partner = d.argmin(-1)
            active = m_r & m_a.any(-1, keepdim=True)
        return active, partner

    def objective(self, reactor_body: Tensor, ctx, t: Tensor) -> Tensor:
        sk = ctx.skeleton
        actor = ctx.actor[..., : reactor_body.shape[-2], :]
        active, partner = self.pairs(reactor_body, actor, sk)
        g = reactor_body.new_zeros(())
        for r in (0, 1):
            jr = arm_chain(sk, r, self.depth)
            for a in (0, 1):
                ja = arm_chain(sk, a, self.depth)
                sel = (active[..., r] & (partner[..., r] == a)).to(reactor_body.dtype)  # (B, W)
                if not bool(sel.any()):
                    continue
                diff = reactor_body[..., jr, :] - actor[..., ja, :]
                dist = torch.sqrt((diff * diff).sum(-1) + 1e-12)  # (B, W, k) [m], smooth at 0
                g = g + (sel[..., None] * dist).sum()
        return g
