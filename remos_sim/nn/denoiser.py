"""One decoder stage of ReMoS (Sec. 3.2): a transformer decoder over the reactor's N x J joint tokens.

Each token is one joint at one frame. An encoder turns the actor's joints into memory tokens; each
decoder block runs self-attention over the reactor tokens, cross-attention into the actor memory
(CoST-XA, spatial-then-temporal XA, or the masked H-XA), then adds the projected diffusion step
("after the attention", Sec. 3.2), then a feed-forward layer. An output head with SiLU and batch
normalization maps each token to X^(0) (3 coordinates). Shapes: (B, N, J, 3) in, (B, N, J, 3) out.

Options beyond the paper (DenoiserConfig, ModelConfig): adaptive layer norm from the step before every
attention (``conditioning="adaln"``), positions in every attention (``positions="rope"``) and context
tokens of the actor around the window in the memory (``context_frames`` of the stage, nn.context).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from remos_sim.nn.attention import HXA, GridPositions, Memory, SelfAttention, make_cross_attention, sinusoidal
from remos_sim.nn.config import DenoiserConfig


def _zero_linear(d_in: int, d_out: int) -> nn.Linear:
    lin = nn.Linear(d_in, d_out)
    nn.init.zeros_(lin.weight)
    nn.init.zeros_(lin.bias)
    return lin


def _modulate(x: Tensor, shift: Tensor, scale: Tensor) -> Tensor:
    """adaLN: (B, ..., d) normalized tokens shifted and scaled by (B, 1.., d) step-dependent vectors."""
    return x * (1.0 + scale) + shift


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

    def forward(self, x: Tensor, pos=None) -> Tensor:
        """x (B, N, J, d) or (B, L, d) actor (and context) tokens; pos: their TokenPositions or None."""
        x = x + self.sa(self.n1(x), pos)
        return x + self.ff(self.n2(x))


class DecoderBlock(nn.Module):
    """Self-attention, cross-attention into the actor, feed-forward (pre-norm), conditioned on step t.

    ``conditioning="add"`` (Sec. 3.2): the projected step is added after the attention. ``"adaln"``: a
    zero-initialized projection of the step gives a shift, a scale and a gate for each of the three
    norms (x <- x + (1 + gate) f(norm(x) (1 + scale) + shift)); a new block is the unconditioned block.
    """

    def __init__(self, cfg: DenoiserConfig, *, masked: bool) -> None:
        super().__init__()
        d = cfg.d_model
        self.masked = masked
        self.adaln = cfg.conditioning == "adaln"
        self.n1, self.n2, self.n3 = nn.LayerNorm(d), nn.LayerNorm(d), nn.LayerNorm(d)
        self.sa = SelfAttention(d, cfg.heads, cfg.dropout)
        self.xa = HXA(d, cfg.heads, cfg.dropout) if masked else make_cross_attention(
            cfg.attention, d, cfg.heads, cfg.dropout
        )
        if self.adaln:
            self.mod = nn.Sequential(nn.SiLU(), _zero_linear(d, 9 * d))
        else:
            self.t_proj = nn.Linear(d, d)
        self.ff = FeedForward(d, cfg.ff_mult, cfg.dropout)

    def modulation(self, t_emb: Tensor) -> tuple[Tensor, ...]:
        """adaLN: nine (B, 1, 1, d) vectors (shift, scale, gate) x (self-attention, cross-attention, ff)."""
        return self.mod(t_emb)[:, None, None, :].chunk(9, dim=-1)

    def forward(
        self,
        x: Tensor,
        memory: Tensor | Memory,
        t_emb: Tensor,
        masks: tuple[Tensor, Tensor] | None,
        pairs: tuple[Tensor, Tensor, Tensor] | None = None,
        pos: GridPositions | None = None,
    ) -> Tensor:
        if self.masked and masks is None:
            raise ValueError("the hand stage needs (mask_reactor, mask_actor)")
        if self.adaln:
            sh1, sc1, g1, sh2, sc2, g2, sh3, sc3, g3 = self.modulation(t_emb)
            x = x + (1.0 + g1) * self.sa(_modulate(self.n1(x), sh1, sc1), None if pos is None else pos.queries())
            h = _modulate(self.n2(x), sh2, sc2)
            y = self.xa(h, memory, masks[0], masks[1], pairs, pos) if self.masked else self.xa(h, memory, pos)
            x = x + (1.0 + g2) * y
            return x + (1.0 + g3) * self.ff(_modulate(self.n3(x), sh3, sc3))
        x = x + self.sa(self.n1(x), None if pos is None else pos.queries())
        if self.masked:
            x = x + self.xa(self.n2(x), memory, masks[0], masks[1], pairs, pos)
        else:
            x = x + self.xa(self.n2(x), memory, pos)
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
      context_frames: (C,) frames, relative to the window's first, of context tokens of the actor
        (nn.context; the body stage with ``ModelConfig.context``); None for none.
    """

    def __init__(self, cfg: DenoiserConfig, num_joints: int, *, masked: bool = False, cond_joints: int = 0,
                 context_frames: Tensor | None = None) -> None:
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
        self.rope = cfg.positions == "rope"
        if self.rope:  # joint embeddings of the queries and keys of every attention
            self.qk_joint_x = nn.Parameter(torch.randn(num_joints, d) * 0.02)
            self.qk_joint_actor = nn.Parameter(torch.randn(num_joints, d) * 0.02)
        if cfg.conditioning == "adaln":  # the output norm too, as DiT's final layer
            self.final_mod = nn.Sequential(nn.SiLU(), _zero_linear(d, 2 * d))
        self.has_context = context_frames is not None
        if self.has_context:
            self.register_buffer("context_frames", torch.as_tensor(context_frames, dtype=torch.float32),
                                 persistent=False)
            self.in_context = nn.Linear(3 * num_joints, d)  # one whole-body token per context frame
            self.context_outside = nn.Parameter(torch.zeros(d))  # added to frames outside the clip

    def _frames(self, N: int, device: torch.device) -> Tensor:
        return sinusoidal(torch.arange(N, device=device), self.cfg.d_model)[None, :, None, :]  # (1, N, 1, d)

    def positions(self, N: int, device: torch.device) -> GridPositions | None:
        """The queries' and keys' positions of a window of N frames (None without ``positions="rope"``)."""
        if not self.rope:
            return None
        ctx = self.context_frames if self.has_context else None
        return GridPositions(torch.arange(N, device=device, dtype=torch.float32), self.qk_joint_x,
                             self.qk_joint_actor, ctx)

    def encode(self, actor: Tensor, context: tuple[Tensor, Tensor] | None = None) -> Tensor | Memory:
        """(B, N, J, 3) standardized actor joints -> (B, N, J, d) memory tokens (independent of t).

        With context tokens (`context` = ((B, C, J, 3) standardized context joints in the window's frame,
        (B, C) bool inside the clip)), the encoder runs over the window's and the context's tokens together
        and a :class:`Memory` comes back.
        """
        B, N = actor.shape[:2]
        m = self.in_actor(actor) + self.joint_actor + self._frames(N, actor.device)
        pos = self.positions(N, actor.device)
        if not self.has_context:
            if context is not None:
                raise ValueError("this stage takes no context")
            for blk in self.encoder:
                m = blk(m, None if pos is None else pos.keys())
            return self.enc_norm(m)
        if context is None:
            raise ValueError("this stage needs the actor's context (nn.context)")
        ctx, inside = context
        C, d = self.context_frames.shape[0], self.cfg.d_model
        if ctx.shape[1] != C or inside.shape != ctx.shape[:2]:
            raise ValueError(f"the context must have {C} frames and a (B, {C}) inside flag, got "
                             f"{tuple(ctx.shape)} and {tuple(inside.shape)}")
        c = self.in_context(ctx.reshape(B, C, -1)) + sinusoidal(self.context_frames, d)[None]
        c = c + (~inside)[..., None].to(c.dtype) * self.context_outside
        tokens = torch.cat([m.reshape(B, -1, d), c], dim=1)  # (B, N*J + C, d)
        for blk in self.encoder:
            tokens = blk(tokens, None if pos is None else pos.keys())
        tokens = self.enc_norm(tokens)
        return Memory(tokens[:, : N * self.num_joints].view(B, N, self.num_joints, d), tokens[:, N * self.num_joints:])

    def forward(
        self,
        z_t: Tensor,
        t: Tensor,
        actor: Tensor | None = None,
        *,
        memory: Tensor | Memory | None = None,
        cond: Tensor | None = None,
        masks: tuple[Tensor, Tensor] | None = None,
        context: tuple[Tensor, Tensor] | None = None,
    ) -> Tensor:
        """X^(0) estimate.

        Args:
          z_t: (B, N, J, 3) noisy reactor joints (standardized).
          t: (B,) long diffusion steps in [0, T).
          actor: (B, N, J, 3) standardized actor joints; or pass `memory` = ``encode(actor)``.
          cond: (B, N, J_c, 3) extra per-frame condition (the reactor body for the hand stage).
          masks: (mask_reactor, mask_actor), each (B, N, J) bool, for the masked (hand) stage.
          context: the actor's context (see :meth:`encode`) where the stage has context tokens and no
            `memory` is passed.
        Returns:
          (B, N, J, 3) the predicted clean joints (standardized).
        """
        B, N, J, _ = z_t.shape
        if J != self.num_joints:
            raise ValueError(f"stage denoises {self.num_joints} joints, got {J}")
        if memory is None:
            if actor is None:
                raise ValueError("pass the actor joints or their memory")
            memory = self.encode(actor, context)
        x = self.in_x(z_t) + self.joint_x + self._frames(N, z_t.device)
        if self.cond is not None:
            if cond is None:
                raise ValueError("this stage needs its per-frame condition")
            x = x + self.cond(cond.reshape(B, N, -1))[:, :, None, :]
        t_emb = self.time_mlp(sinusoidal(t.reshape(-1).expand(B), self.cfg.d_model))
        pairs = HXA.active_pairs(*masks, dtype=x.dtype) if masks is not None else None
        pos = self.positions(N, z_t.device)
        for blk in self.blocks:
            x = blk(x, memory, t_emb, masks, pairs, pos)
        h = self.norm(x)
        if self.cfg.conditioning == "adaln":
            shift, scale = self.final_mod(t_emb)[:, None, None, :].chunk(2, dim=-1)
            h = _modulate(h, shift, scale)
        return self.head(h)
