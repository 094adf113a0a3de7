"""Model configuration: frozen keyword-only dataclasses that round-trip through JSON.

The configuration stores the skeleton (name, joint names, parents), so a checkpoint rebuilds the
body/hand partition of the data it was trained on and is tied to no particular skeleton.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

from remos_sim.errors import CheckpointError
from remos_sim.skeleton import Skeleton, resolve_skeleton

ATTENTIONS = ("costxa", "spatial-temporal")
CONDITIONINGS = ("add", "adaln")
POSITIONS = ("input", "rope")


@dataclasses.dataclass(frozen=True, kw_only=True)
class DenoiserConfig:
    """One transformer decoder stage (body or hands).

    Attributes:
      d_model: token width.
      layers: decoder blocks (self-attention, cross-attention, timestep projection, feed-forward).
      heads: attention heads; must divide `d_model`.
      ff_mult: feed-forward width as a multiple of `d_model`.
      dropout: dropout rate inside the blocks (training only).
      attention: ``costxa`` (Eq. 6, all N*J x N*J token pairs at once) or ``spatial-temporal``
        (the ``no-costxa`` ablation: per-frame cross-attention over joints, then per-joint over frames).
      encoder_layers: self-attention blocks of the actor encoder.
      conditioning: how the diffusion step enters each decoder block. ``add`` (the paper, Sec. 3.2): a
        projection of it is added to the tokens after the attention. ``adaln`` (not in the paper; adaptive
        layer norm, DiT's adaLN-Zero without the zero gate): it shifts, scales and gates every norm of the
        block, before its attentions, from a zero-initialized projection, so a new block computes
        exactly the unconditioned block and the step reaches the first attention of the first block.
      positions: ``input`` (the paper): frame sinusoids and joint embeddings added to the tokens once,
        at the input. ``rope`` (not in the paper): also in every attention, rotary frame positions (Su et
        al. 2021; so q.k depends on the frame offset) and learned joint embeddings added to the
        queries' and keys' inputs (DETR-style; values stay free of them).
    """

    d_model: int = 64
    layers: int = 2
    heads: int = 4
    ff_mult: int = 2
    dropout: float = 0.0
    attention: Literal["costxa", "spatial-temporal"] = "costxa"
    encoder_layers: int = 1
    conditioning: Literal["add", "adaln"] = "add"
    positions: Literal["input", "rope"] = "input"

    def __post_init__(self) -> None:
        if self.conditioning not in CONDITIONINGS:
            raise CheckpointError(f"conditioning must be one of {CONDITIONINGS}, got {self.conditioning!r}")
        if self.positions not in POSITIONS:
            raise CheckpointError(f"positions must be one of {POSITIONS}, got {self.positions!r}")
        if self.positions == "rope" and (self.d_model // max(1, self.heads)) % 2:
            raise CheckpointError(f"rotary positions need an even head width, got d_model {self.d_model} / "
                                  f"heads {self.heads}")
        if self.d_model < 1 or self.layers < 1 or self.heads < 1 or self.ff_mult < 1 or self.encoder_layers < 0:
            raise CheckpointError(f"denoiser sizes must be positive, got {self}")
        if self.d_model % self.heads:
            raise CheckpointError(f"d_model ({self.d_model}) must be a multiple of heads ({self.heads})")
        if self.attention not in ATTENTIONS:
            raise CheckpointError(f"attention must be one of {ATTENTIONS}, got {self.attention!r}")
        if not 0.0 <= self.dropout < 1.0:
            raise CheckpointError(f"dropout must be in [0, 1), got {self.dropout}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class ModelConfig:
    """The whole cascade.

    Attributes:
      skeleton, joint_names, parents: the skeleton of the training data (`resolve_skeleton` rebuilds it).
      window: frames per window N the model sees (clips longer than it are synthesized window by window).
      body, hands: the two stages. `hands` is unused for a skeleton without finger joints.
      cascade: False for the ``no-cascade`` ablation: one transformer (`body` config) over all J joints.
      diffusion: False for the ``no-diffusion`` ablation: the same transformer as a direct regressor,
        called with t = 0 and z_t = 0.
      mask_threshold: [m] wrist-to-other-body distance below which a hand interacts (Eq. 4 masks).
      face_actor: normalize with the pair turned so the actor faces +X (motion.normalize; not in the
        paper, whose normalization is the translation alone: False).
      window_frame: translate each window by the actor's root at its first frame instead of at every
        frame (motion.normalize; not in the paper: False).
      T, beta_start, beta_end: the linear beta schedule (Sec. 5.1; see diffusion.schedule).
      zero_snr: rescale it to zero terminal SNR (diffusion.schedule; not in the paper).
      context: frames of the actor's clip on each side of a window that the body stage also sees (nn.context;
        not in the paper: 0, the window alone).
      context_stride: one context frame every this many frames (a lower-rate stream of the actor).
    """

    skeleton: str
    joint_names: tuple[str, ...]
    parents: tuple[int, ...]
    window: int = 20
    body: DenoiserConfig = dataclasses.field(default_factory=DenoiserConfig)
    hands: DenoiserConfig = dataclasses.field(default_factory=DenoiserConfig)
    cascade: bool = True
    diffusion: bool = True
    mask_threshold: float = 0.25
    face_actor: bool = True
    window_frame: bool = False
    T: int = 500
    beta_start: float = 1e-4
    beta_end: float = 0.02
    zero_snr: bool = False
    context: int = 0
    context_stride: int = 4

    def __post_init__(self) -> None:
        object.__setattr__(self, "joint_names", tuple(str(n) for n in self.joint_names))
        object.__setattr__(self, "parents", tuple(int(p) for p in self.parents))
        if len(self.joint_names) != len(self.parents):
            raise CheckpointError(
                f"joint_names ({len(self.joint_names)}) and parents ({len(self.parents)}) differ in length"
            )
        if self.window < 2:
            raise CheckpointError(f"window must be at least 2 frames, got {self.window}")
        if self.context < 0 or self.context_stride < 1 or (self.context and self.context < self.context_stride):
            raise CheckpointError(f"context must be 0 or at least context_stride frames, context_stride >= 1; got "
                                  f"{self.context} and {self.context_stride}")
        if self.T < 2 or not 0 < self.beta_start < self.beta_end < 1:
            raise CheckpointError(
                f"schedule needs T >= 2 and 0 < beta_start < beta_end < 1, got {self.T}, "
                f"{self.beta_start}, {self.beta_end}"
            )

    @classmethod
    def for_skeleton(cls, skeleton: Skeleton, **kwargs: Any) -> ModelConfig:
        """A configuration for `skeleton`; other fields from `kwargs`."""
        return cls(skeleton=skeleton.name, joint_names=skeleton.joint_names, parents=skeleton.parents, **kwargs)

    def resolve_skeleton(self) -> Skeleton:
        return resolve_skeleton(self.skeleton, self.joint_names, self.parents)

    def replace(self, **changes: Any) -> ModelConfig:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe dict (tuples become lists)."""
        d = dataclasses.asdict(self)
        d["joint_names"] = list(self.joint_names)
        d["parents"] = list(self.parents)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelConfig:
        """The inverse of :meth:`to_dict`; unknown or missing keys raise CheckpointError."""
        if not isinstance(d, dict):
            raise CheckpointError(f"model config must be a JSON object, got {type(d).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise CheckpointError(f"model config has unknown keys {unknown}; known: {sorted(known)}")
        try:
            kw = dict(d)
            kw.setdefault("face_actor", False)  # written before the option: the translation alone
            for stage in ("body", "hands"):
                if stage in kw:
                    kw[stage] = DenoiserConfig(**kw[stage])
            return cls(**kw)
        except TypeError as e:
            raise CheckpointError(f"model config is malformed: {e}") from None
