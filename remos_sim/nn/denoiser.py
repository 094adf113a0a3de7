"""One decoder stage of ReMoS (Sec. 3.2): a transformer decoder over the reactor's N x J joint tokens.

Each token is one joint at one frame. An encoder turns the actor's joints into memory tokens; each
decoder block runs self-attention over the reactor tokens, cross-attention into the actor memory
(CoST-XA, spatial-then-temporal XA, or the masked H-XA), then adds the projected diffusion step
("after the attention", Sec. 3.2), then a feed-forward layer. An output head with SiLU and batch
normalization maps each token to X^(0) (3 coordinates). Shapes: (B, N, J, 3) in, (B, N, J, 3) out.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from remos_sim.nn.attention import HXA, SelfAttention, make_cross_attention, sinusoidal
from remos_sim.nn.config import DenoiserConfig


class FeedForward(nn.Module):
    def __init__(self, d: int, mult: int, dropout: float) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(d, mult * d), nn.SiLU(), nn.Dropout(dropout), nn.Linear(mult * d, d))

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x)


class EncoderBlock(nn.Module):
    """Pre-norm self-attention and feed-forward over (B, N, J, d) actor tokens."""

    def __init__(self, cfg: DenoiserConfig) -> None:
        super().__init__()
        d = cfg.d_model
        self.n1, self.n2 = nn.LayerNorm(d), nn.LayerNorm(d)
        self.sa = SelfAttention(d, cfg.heads, cfg.dropout)
        self.ff = FeedForward(d, cfg.ff_mult, cfg.dropout)

    def forward(self, x: Tensor) -> Tensor:
        x = x + self.sa(self.n1(x))
        return x + self.ff(self.n2(x))


class DecoderBlock(nn.Module):
    """Self-attention, cross-attention into the actor, + projected step t, feed-forward (pre-norm)."""

    def __init__(self, cfg: DenoiserConfig, *, masked: bool) -> None:
        super().__init__()
        d = cfg.d_model
        self.masked = masked
        self.n1, self.n2, self.n3 = nn.LayerNorm(d), nn.LayerNorm(d), nn.LayerNorm(d)
        self.sa = SelfAttention(d, cfg.heads, cfg.dropout)
        self.xa = HXA(d, cfg.heads, cfg.dropout) if masked else make_cross_attention(
            cfg.attention, d, cfg.heads, cfg.dropout
        )
        self.t_proj = nn.Linear(d, d)
        self.ff = FeedForward(d, cfg.ff_mult, cfg.dropout)

    def forward(
        self,
        x: Tensor,
        memory: Tensor,
        t_emb: Tensor,
        masks: tuple[Tensor, Tensor] | None,
        pairs: tuple[Tensor, Tensor] | None = None,
    ) -> Tensor:
        x = x + self.sa(self.n1(x))
        if self.masked:
            if masks is None:
                raise ValueError("the hand stage needs (mask_reactor, mask_actor)")
            x = x + self.xa(self.n2(x), memory, masks[0], masks[1], pairs)
        else:
            x = x + self.xa(self.n2(x), memory)
        x = x + self.t_proj(t_emb)[:, None, None, :]  # the step enters after the attention (Sec. 3.2)
        return x + self.ff(self.n3(x))


class OutputHead(nn.Module):
    """Fully-connected layers with batch normalization and SiLU: (B, N, J, d) -> (B, N, J, 3)."""

    def __init__(self, d: int) -> None:
        super().__init__()
        self.fc = nn.Linear(d, d)
        self.bn = nn.BatchNorm1d(d)
        self.act = nn.SiLU()
        self.out = nn.Linear(d, 3)

    def forward(self, x: Tensor) -> Tensor:
        shape = x.shape
        h = self.bn(self.fc(x).reshape(-1, shape[-1]))
        return self.out(self.act(h)).view(*shape[:-1], 3)


class StageDenoiser(nn.Module):
    """A decoder stage predicting X^(0) of `num_joints` reactor joints.

    Args:
      cfg: the stage's sizes and attention kind.
      num_joints: J, the reactor joints this stage denoises (and the actor joints it attends to).
      masked: True for the hand stage (H-XA with interaction masks, Eq. 7).
      cond_joints: joints of an extra per-frame condition (the generated reactor body for the hand
        stage, Eq. 4), embedded per frame and added to every token of that frame; 0 for none.
    """

    def __init__(self, cfg: DenoiserConfig, num_joints: int, *, masked: bool = False, cond_joints: int = 0) -> None:
        super().__init__()
        d = cfg.d_model
        self.cfg = cfg
        self.num_joints = num_joints
        self.in_x = nn.Linear(3, d)
        self.in_actor = nn.Linear(3, d)
        self.joint_x = nn.Parameter(torch.randn(num_joints, d) * 0.02)
        self.joint_actor = nn.Parameter(torch.randn(num_joints, d) * 0.02)
        self.time_mlp = nn.Sequential(nn.Linear(d, d), nn.SiLU(), nn.Linear(d, d))
        self.cond = nn.Linear(3 * cond_joints, d) if cond_joints else None
        self.encoder = nn.ModuleList(EncoderBlock(cfg) for _ in range(cfg.encoder_layers))
        self.enc_norm = nn.LayerNorm(d)
        self.blocks = nn.ModuleList(DecoderBlock(cfg, masked=masked) for _ in range(cfg.layers))
        self.norm = nn.LayerNorm(d)
        self.head = OutputHead(d)

    def _frames(self, N: int, device: torch.device) -> Tensor:
        return sinusoidal(torch.arange(N, device=device), self.cfg.d_model)[None, :, None, :]  # (1, N, 1, d)

    def encode(self, actor: Tensor) -> Tensor:
        """(B, N, J, 3) standardized actor joints -> (B, N, J, d) memory tokens (independent of t)."""
        m = self.in_actor(actor) + self.joint_actor + self._frames(actor.shape[1], actor.device)
        for blk in self.encoder:
            m = blk(m)
        return self.enc_norm(m)

    def forward(
        self,
        z_t: Tensor,
        t: Tensor,
        actor: Tensor | None = None,
        *,
        memory: Tensor | None = None,
        cond: Tensor | None = None,
        masks: tuple[Tensor, Tensor] | None = None,
    ) -> Tensor:
        """X^(0) estimate.

        Args:
          z_t: (B, N, J, 3) noisy reactor joints (standardized).
          t: (B,) long diffusion steps in [0, T).
          actor: (B, N, J, 3) standardized actor joints; or pass `memory` = ``encode(actor)``.
          cond: (B, N, J_c, 3) extra per-frame condition (the reactor body for the hand stage).
          masks: (mask_reactor, mask_actor), each (B, N, J) bool, for the masked (hand) stage.
        Returns:
          (B, N, J, 3) the predicted clean joints (standardized).
        """
        B, N, J, _ = z_t.shape
        if J != self.num_joints:
            raise ValueError(f"stage denoises {self.num_joints} joints, got {J}")
        if memory is None:
            if actor is None:
                raise ValueError("pass the actor joints or their memory")
            memory = self.encode(actor)
        x = self.in_x(z_t) + self.joint_x + self._frames(N, z_t.device)
        if self.cond is not None:
            if cond is None:
                raise ValueError("this stage needs its per-frame condition")
            x = x + self.cond(cond.reshape(B, N, -1))[:, :, None, :]
        t_emb = self.time_mlp(sinusoidal(t.reshape(-1).expand(B), self.cfg.d_model))
        pairs = HXA.pair_mask(*masks, dtype=x.dtype) if masks is not None else None
        for blk in self.blocks:
            x = blk(x, memory, t_emb, masks, pairs)
        return self.head(self.norm(x))
