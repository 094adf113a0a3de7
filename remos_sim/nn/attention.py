"""Attention blocks of the ReMoS decoders: CoST-XA (Eq. 6), spatial-then-temporal XA, H-XA (Eq. 7).

Tokens are laid out as (B, N, J, d): batch, frames, joints, channels. All attention goes through
``torch.nn.functional.scaled_dot_product_attention`` (fused kernels on CPU and GPU).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn


def sinusoidal(positions: Tensor, dim: int) -> Tensor:
    """(..., dim) sinusoidal embedding of (...,) positions (frame indices or diffusion steps)."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=positions.device, dtype=torch.float32) / half)
    ang = positions.to(torch.float32)[..., None] * freqs
    emb = torch.cat([torch.sin(ang), torch.cos(ang)], dim=-1)
    return F.pad(emb, (0, dim - 2 * half)) if dim % 2 else emb


class MultiHeadAttention(nn.Module):
    """Multi-head attention of queries x (B, Lq, d) over a context (B, Lk, d)."""

    def __init__(self, d_model: int, heads: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.heads = heads
        self.dropout = dropout
        self.q = nn.Linear(d_model, d_model)
        self.kv = nn.Linear(d_model, 2 * d_model)
        self.out = nn.Linear(d_model, d_model)

    def forward(self, x: Tensor, context: Tensor, attn_mask: Tensor | None = None) -> Tensor:
        """Args: x (B, Lq, d); context (B, Lk, d); attn_mask (B, 1, Lq, Lk): bool (True = may attend) or
        additive float."""
        B, Lq, d = x.shape
        h = self.heads
        q = self.q(x).view(B, Lq, h, d // h).transpose(1, 2)  # (B, h, Lq, d_h)
        k, v = self.kv(context).view(B, context.shape[1], 2, h, d // h).permute(2, 0, 3, 1, 4)
        if attn_mask is not None and attn_mask.is_floating_point() and attn_mask.dtype != q.dtype:
            attn_mask = attn_mask.to(q.dtype)  # under autocast q may be bf16
        y = F.scaled_dot_product_attention(
            q, k, v, attn_mask=attn_mask, dropout_p=self.dropout if self.training else 0.0
        )  # (B, h, Lq, d_h)
        return self.out(y.transpose(1, 2).reshape(B, Lq, d))


class SelfAttention(nn.Module):
    """Self-attention over all N*J tokens of a (B, N, J, d) sequence."""

    def __init__(self, d_model: int, heads: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.attn = MultiHeadAttention(d_model, heads, dropout)

    def forward(self, x: Tensor) -> Tensor:
        B, N, J, d = x.shape
        flat = x.reshape(B, N * J, d)
        return self.attn(flat, flat).view(B, N, J, d)


class CoSTXA(nn.Module):
    """Combined spatio-temporal cross-attention (Eq. 6).

    softmax(Q_B K_B^T / sqrt(d_K)) V_B with Q_B from the reactor's N*J tokens and K_B, V_B from the
    actor's N*J' tokens: one (N*J) x (N*J') attention matrix over every (frame, joint) pair, not one
    attention per frame.
    """

    def __init__(self, d_model: int, heads: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.attn = MultiHeadAttention(d_model, heads, dropout)

    def forward(self, x: Tensor, memory: Tensor) -> Tensor:
        """x (B, N, J, d) reactor tokens; memory (B, N', J', d) actor tokens -> (B, N, J, d)."""
        B, N, J, d = x.shape
        out = self.attn(x.reshape(B, N * J, d), memory.reshape(B, -1, d))
        return out.view(B, N, J, d)


class SpatialTemporalXA(nn.Module):
    """The ``no-costxa`` ablation (InterFormer-style): spatial cross-attention within each frame
    (J x J'), then temporal cross-attention along each joint (N x N'), in sequence."""

    def __init__(self, d_model: int, heads: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.spatial = MultiHeadAttention(d_model, heads, dropout)
        self.temporal = MultiHeadAttention(d_model, heads, dropout)
        self.norm = nn.LayerNorm(d_model)

    def forward(self, x: Tensor, memory: Tensor) -> Tensor:
        """x (B, N, J, d); memory (B, N, J, d) (the same frames and joints) -> (B, N, J, d)."""
        B, N, J, d = x.shape
        if memory.shape[1:3] != (N, J):
            raise ValueError(f"spatial-temporal XA needs memory of {(N, J)} tokens, got {tuple(memory.shape[1:3])}")
        s = self.spatial(x.reshape(B * N, J, d), memory.reshape(B * N, J, d)).view(B, N, J, d)
        y = self.norm(x + s)
        tq = y.transpose(1, 2).reshape(B * J, N, d)
        tk = memory.transpose(1, 2).reshape(B * J, N, d)
        t = self.temporal(tq, tk).view(B, J, N, d).transpose(1, 2)
        return s + t


class HXA(nn.Module):
    """Hand-interaction-aware cross-attention (Eq. 7).

    The masks 1_{H_R} (reactor, on the queries) and 1_{H_A} (actor, on the keys) are applied as hard
    masks: a reactor finger token attends only to actor finger tokens whose hand interacts, and only
    when its own hand interacts; every other weight is exactly zero and a masked query's output is
    zero (its token passes through the residual unchanged). Multiplying Q and K by the masks
    literally would give masked pairs the logit 0 - a uniform share of the weight rather than none.
    """

    def __init__(self, d_model: int, heads: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.attn = MultiHeadAttention(d_model, heads, dropout)

    @staticmethod
    def pair_mask(
        mask_reactor: Tensor, mask_actor: Tensor, dtype: torch.dtype = torch.float32
    ) -> tuple[Tensor, Tensor]:
        """(B, 1, Lq, Lk) additive mask (0 where a pair may attend, -inf elsewhere) and (B, Lq) bool rows
        with at least one allowed key.

        Rows without an allowed key are opened fully (so softmax stays finite) and zeroed afterwards.
        An additive float mask runs about twice as fast as a boolean one in SDPA on the CPU.
        """
        q = mask_reactor.reshape(mask_reactor.shape[0], -1).bool()  # (B, Lq)
        k = mask_actor.reshape(mask_actor.shape[0], -1).bool()  # (B, Lk)
        pairs = q[:, :, None] & k[:, None, :]
        rows = pairs.any(-1)  # (B, Lq)
        pairs = pairs | ~rows[:, :, None]
        bias = torch.zeros(pairs.shape, dtype=dtype, device=pairs.device).masked_fill_(~pairs, float("-inf"))
        return bias[:, None], rows

    def forward(
        self,
        x: Tensor,
        memory: Tensor,
        mask_reactor: Tensor,
        mask_actor: Tensor,
        pairs: tuple[Tensor, Tensor] | None = None,
    ) -> Tensor:
        """x (B, N, J_H, d) reactor finger tokens; memory (B, N, J_H, d) actor finger tokens;
        mask_reactor, mask_actor (B, N, J_H) bool -> (B, N, J_H, d). `pairs`: a precomputed
        ``pair_mask(mask_reactor, mask_actor)`` (shared by the blocks of one forward pass)."""
        B, N, J, d = x.shape
        pairs, rows = pairs if pairs is not None else self.pair_mask(mask_reactor, mask_actor)
        out = self.attn(x.reshape(B, N * J, d), memory.reshape(B, -1, d), attn_mask=pairs)
        out = out * rows[..., None].to(out.dtype)
        return out.view(B, N, J, d)

    def weights(self, x: Tensor, memory: Tensor, mask_reactor: Tensor, mask_actor: Tensor) -> Tensor:
        """(B, heads, N*J_H, N*J_H) the effective attention weights (for inspection and tests)."""
        B, N, J, d = x.shape
        a = self.attn
        h = a.heads
        q = a.q(x.reshape(B, N * J, d)).view(B, N * J, h, d // h).transpose(1, 2)
        k = a.kv(memory.reshape(B, -1, d))[..., :d].view(B, -1, h, d // h).transpose(1, 2)
        pairs, rows = self.pair_mask(mask_reactor, mask_actor)
        logits = (q @ k.transpose(-1, -2)) / math.sqrt(d // h)
        w = torch.softmax(logits + pairs, dim=-1)
        return w * rows[:, None, :, None].to(w.dtype)


def make_cross_attention(kind: str, d_model: int, heads: int, dropout: float) -> nn.Module:
    """The body stage's cross-attention: ``costxa`` or ``spatial-temporal``."""
    if kind == "costxa":
        return CoSTXA(d_model, heads, dropout)
    if kind == "spatial-temporal":
        return SpatialTemporalXA(d_model, heads, dropout)
    raise ValueError(f"unknown attention {kind!r}")
