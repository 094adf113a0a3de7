"""Attention blocks of the ReMoS decoders: CoST-XA (Eq. 6), spatial-then-temporal XA, H-XA (Eq. 7).

Tokens are laid out as (B, N, J, d): batch, frames, joints, channels. All attention goes through
``torch.nn.functional.scaled_dot_product_attention`` (fused kernels on CPU and GPU).

Optional positions in every attention (``DenoiserConfig.positions == "rope"``): rotary frame positions on
the queries and keys and joint embeddings added to their inputs (:class:`TokenPositions`,
:class:`GridPositions`); without them each attention computes exactly what it did before the option.
An actor memory may carry context tokens beside its window tokens (:class:`Memory`, nn.context).
"""

from __future__ import annotations

import dataclasses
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


def rotary(x: Tensor, frames: Tensor) -> Tensor:
    """Rotary position embedding (Su et al. 2021) of (B, h, L, d_h) queries or keys at (L,) frame positions.

    Channel i and i + d_h/2 are turned together by the angle frames * 10000^(-2i/d_h), so the dot product of
    a rotated query and key depends on their frames only through the frame offset. d_h must be even.
    """
    half = x.shape[-1] // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=x.device, dtype=torch.float32) / half)
    ang = frames.to(device=x.device, dtype=torch.float32)[:, None] * freqs  # (L, half)
    cos, sin = ang.cos().to(x.dtype), ang.sin().to(x.dtype)
    x1, x2 = x[..., :half], x[..., half:]
    return torch.cat([x1 * cos - x2 * sin, x1 * sin + x2 * cos], dim=-1)


@dataclasses.dataclass(frozen=True)
class TokenPositions:
    """Where each of L tokens sits, for the queries or keys of one attention.

    Attributes:
      frames: (L,) float frame of each token (rotary, relative to the window's first frame).
      joints: (L, d) embedding added to the tokens before the query or key projection (not the value).
    """

    frames: Tensor
    joints: Tensor


@dataclasses.dataclass(frozen=True)
class GridPositions:
    """The positions of a stage's tokens: reactor tokens (queries) on an N x J grid, actor tokens (keys)
    on an N x J' grid, then C context tokens (whole-body tokens at their own frames, no joint).

    Attributes:
      frames: (N,) the window's frames.
      joints_q, joints_k: (J, d), (J', d) joint embeddings of reactor and actor tokens.
      context_frames: (C,) frames of the context tokens (before 0 and after N - 1), or None.
    """

    frames: Tensor
    joints_q: Tensor
    joints_k: Tensor
    context_frames: Tensor | None = None

    @staticmethod
    def _grid(frames: Tensor, joints: Tensor) -> TokenPositions:
        N, J = frames.shape[0], joints.shape[0]
        return TokenPositions(frames.repeat_interleave(J), joints.repeat(N, 1))

    def queries(self) -> TokenPositions:
        """The N*J reactor tokens, frame-major (as ``x.reshape(B, N * J, d)``)."""
        return self._grid(self.frames, self.joints_q)

    def keys(self, *, context: bool = True) -> TokenPositions:
        """The N*J' actor tokens, then (with `context`) the C context tokens."""
        k = self._grid(self.frames, self.joints_k)
        if not context or self.context_frames is None:
            return k
        C, d = self.context_frames.shape[0], self.joints_k.shape[1]
        return TokenPositions(torch.cat([k.frames, self.context_frames]),
                              torch.cat([k.joints, self.joints_k.new_zeros(C, d)]))


@dataclasses.dataclass(frozen=True)
class Memory:
    """An actor memory: (B, N, J', d) window tokens and (B, C, d) context tokens or None."""

    window: Tensor
    context: Tensor | None = None

    def flat(self) -> Tensor:
        """(B, N*J' + C, d) all tokens, frame-major, the context last."""
        B, d = self.window.shape[0], self.window.shape[-1]
        w = self.window.reshape(B, -1, d)
        return w if self.context is None else torch.cat([w, self.context], dim=1)


def _memory(memory: Tensor | Memory) -> Memory:
    return memory if isinstance(memory, Memory) else Memory(memory)


class MultiHeadAttention(nn.Module):
    """Multi-head attention of queries x (B, Lq, d) over a context (B, Lk, d)."""

    def __init__(self, d_model: int, heads: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.heads = heads
        self.dropout = dropout
        self.q = nn.Linear(d_model, d_model)
        self.kv = nn.Linear(d_model, 2 * d_model)
        self.out = nn.Linear(d_model, d_model)

    def qk(self, x: Tensor, context: Tensor, pos_q: TokenPositions | None = None,
           pos_k: TokenPositions | None = None) -> tuple[Tensor, Tensor, Tensor]:
        """(q, k, v), each (B, h, L, d_h), with the positions applied to q and k where given."""
        B, Lq, d = x.shape
        Lk, h = context.shape[1], self.heads
        q = self.q(x if pos_q is None else x + pos_q.joints).view(B, Lq, h, d // h).transpose(1, 2)
        k, v = self.kv(context).view(B, Lk, 2, h, d // h).permute(2, 0, 3, 1, 4)
        if pos_k is not None:  # W_k (c + e) + b: the joint embedding reaches the keys only
            e = F.linear(pos_k.joints.to(k.dtype), self.kv.weight[:d].to(k.dtype))
            k = rotary(k + e.view(1, Lk, h, d // h).transpose(1, 2), pos_k.frames)
        if pos_q is not None:
            q = rotary(q, pos_q.frames)
        return q, k, v

    def forward(self, x: Tensor, context: Tensor, attn_mask: Tensor | None = None,
                pos_q: TokenPositions | None = None, pos_k: TokenPositions | None = None) -> Tensor:
        """Args: x (B, Lq, d); context (B, Lk, d); attn_mask (B, 1, Lq, Lk): bool (True = may attend) or
        additive float; pos_q, pos_k: positions of the Lq queries and Lk keys (None: none)."""
        B, Lq, d = x.shape
        q, k, v = self.qk(x, context, pos_q, pos_k)  # (B, h, L, d_h)
        if attn_mask is not None and attn_mask.is_floating_point() and attn_mask.dtype != q.dtype:
            attn_mask = attn_mask.to(q.dtype)  # under autocast q may be bf16
        y = F.scaled_dot_product_attention(
            q, k, v, attn_mask=attn_mask, dropout_p=self.dropout if self.training else 0.0
        )  # (B, h, Lq, d_h)
        return self.out(y.transpose(1, 2).reshape(B, Lq, d))


class SelfAttention(nn.Module):
    """Self-attention over all N*J tokens of a (B, N, J, d) sequence (or all L tokens of a (B, L, d) one)."""

    def __init__(self, d_model: int, heads: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.attn = MultiHeadAttention(d_model, heads, dropout)

    def forward(self, x: Tensor, pos: TokenPositions | None = None) -> Tensor:
        flat = x.reshape(x.shape[0], -1, x.shape[-1])
        return self.attn(flat, flat, pos_q=pos, pos_k=pos).view(x.shape)

    def weights(self, x: Tensor, pos: TokenPositions | None = None) -> Tensor:
        """(B, heads, L, L) the attention weights (for inspection and tests)."""
        flat = x.reshape(x.shape[0], -1, x.shape[-1])
        q, k, _ = self.attn.qk(flat, flat, pos, pos)
        return torch.softmax((q @ k.transpose(-1, -2)) / math.sqrt(q.shape[-1]), dim=-1)


class CoSTXA(nn.Module):
    """Combined spatio-temporal cross-attention (Eq. 6).

    softmax(Q_B K_B^T / sqrt(d_K)) V_B with Q_B from the reactor's N*J tokens and K_B, V_B from the
    actor's N*J' tokens: one (N*J) x (N*J') attention matrix over every (frame, joint) pair, not one
    attention per frame.
    """

    def __init__(self, d_model: int, heads: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.attn = MultiHeadAttention(d_model, heads, dropout)

    def forward(self, x: Tensor, memory: Tensor | Memory, pos: GridPositions | None = None) -> Tensor:
        """x (B, N, J, d) reactor tokens; memory (B, N', J', d) actor tokens (and any context tokens, which
        every reactor token attends to as well) -> (B, N, J, d)."""
        B, N, J, d = x.shape
        pq, pk = (None, None) if pos is None else (pos.queries(), pos.keys())
        out = self.attn(x.reshape(B, N * J, d), _memory(memory).flat(), pos_q=pq, pos_k=pk)
        return out.view(B, N, J, d)


class SpatialTemporalXA(nn.Module):
    """The ``no-costxa`` ablation (InterFormer-style): spatial cross-attention within each frame
    (J x J'), then temporal cross-attention along each joint (N x N'), in sequence."""

    def __init__(self, d_model: int, heads: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.spatial = MultiHeadAttention(d_model, heads, dropout)
        self.temporal = MultiHeadAttention(d_model, heads, dropout)
        self.norm = nn.LayerNorm(d_model)

    def forward(self, x: Tensor, memory: Tensor | Memory, pos: GridPositions | None = None) -> Tensor:
        """x (B, N, J, d); memory (B, N, J, d) (the same frames and joints; its context tokens join the keys
        of every joint's temporal attention) -> (B, N, J, d)."""
        B, N, J, d = x.shape
        mem = _memory(memory)
        win = mem.window
        if win.shape[1:3] != (N, J):
            raise ValueError(f"spatial-temporal XA needs memory of {(N, J)} tokens, got {tuple(win.shape[1:3])}")
        ps_q = ps_k = pt_q = pt_k = None
        if pos is not None:  # within a frame only the joint tells tokens apart, along a joint only the frame
            zeros = pos.frames.new_zeros(J)
            ps_q, ps_k = TokenPositions(zeros, pos.joints_q), TokenPositions(zeros, pos.joints_k)
            kf = pos.frames if pos.context_frames is None else torch.cat([pos.frames, pos.context_frames])
            pt_q = TokenPositions(pos.frames, pos.joints_q.new_zeros(N, d))
            pt_k = TokenPositions(kf, pos.joints_q.new_zeros(kf.shape[0], d))
        s = self.spatial(x.reshape(B * N, J, d), win.reshape(B * N, J, d), pos_q=ps_q, pos_k=ps_k).view(B, N, J, d)
        y = self.norm(x + s)
        tq = y.transpose(1, 2).reshape(B * J, N, d)
        tk = win.transpose(1, 2).reshape(B * J, N, d)
        if mem.context is not None:
            C = mem.context.shape[1]
            tk = torch.cat([tk, mem.context[:, None].expand(B, J, C, d).reshape(B * J, C, d)], dim=1)
        t = self.temporal(tq, tk, pos_q=pt_q, pos_k=pt_k).view(B, J, N, d).transpose(1, 2)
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
        q = mask_reactor.flatten(1).bool()  # (B, Lq)
        k = mask_actor.flatten(1).bool()  # (B, Lk)
        pairs = q[:, :, None] & k[:, None, :]
        rows = pairs.any(-1)  # (B, Lq)
        pairs = pairs | ~rows[:, :, None]
        bias = torch.zeros(pairs.shape, dtype=dtype, device=pairs.device).masked_fill_(~pairs, float("-inf"))
        return bias[:, None], rows

    @staticmethod
    def active_pairs(
        mask_reactor: Tensor, mask_actor: Tensor, dtype: torch.dtype = torch.float32
    ) -> tuple[Tensor, Tensor, Tensor]:
        """:meth:`pair_mask` of only the batch items in which some pair may attend: (B', 1, Lq, Lk) mask,
        (B, Lq) rows (all items) and (B',) long indices of the B' items.

        An item without an interacting hand pair gets exactly zero from H-XA, so its attention is not
        computed at all: most windows of most clips (every window without a hand near the other person).
        """
        q, k = mask_reactor.flatten(1).bool(), mask_actor.flatten(1).bool()
        active = torch.nonzero(q.any(-1) & k.any(-1)).flatten()
        bias, rows_active = HXA.pair_mask(q[active], k[active], dtype)
        rows = torch.zeros_like(q).index_copy_(0, active, rows_active)
        return bias, rows, active

    def forward(
        self,
        x: Tensor,
        memory: Tensor,
        mask_reactor: Tensor,
        mask_actor: Tensor,
        pairs: tuple[Tensor, Tensor, Tensor] | None = None,
        pos: GridPositions | None = None,
    ) -> Tensor:
        """x (B, N, J_H, d) reactor finger tokens; memory (B, N, J_H, d) actor finger tokens;
        mask_reactor, mask_actor (B, N, J_H) bool -> (B, N, J_H, d). `pairs`: a precomputed
        ``active_pairs(mask_reactor, mask_actor)`` (shared by the blocks of one forward pass).

        Only the batch items with an interacting pair go through the attention; the others' output is
        exactly zero (as every masked query's is)."""
        B, N, J, d = x.shape
        bias, rows, active = pairs if pairs is not None else self.active_pairs(mask_reactor, mask_actor, x.dtype)
        out = x.new_zeros(B, N * J, d)
        if active.numel():
            pq, pk = (None, None) if pos is None else (pos.queries(), pos.keys(context=False))
            y = self.attn(x[active].reshape(-1, N * J, d), _memory(memory).window[active].reshape(len(active), -1, d),
                          attn_mask=bias, pos_q=pq, pos_k=pk)
            out = out.index_copy(0, active, y * rows[active][..., None].to(y.dtype))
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
