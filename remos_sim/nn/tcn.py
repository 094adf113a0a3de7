"""Small temporal convolution networks over the actor's motion, shared by the touch and placement predictors.

A predictor of this kind reads the actor alone (per-frame features of :func:`remos_sim.nn.touch.touch_features`),
is trained in minutes on the synthetic data and is stored as one folder: ``<name>.safetensors`` (the weights
and the features' standardization) and ``config.json`` (``{"<name>": config, "meta": {...}}``), both written
atomically.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from remos_sim.errors import CheckpointError


class TemporalConvNet(nn.Module):
    """(B, N, F) features -> (B, N, outputs): standardization, a 1x1 input layer, `layers` pre-norm residual
    blocks of dilated convolutions (dilations 1, 2, 4, ...; replicate padding, so any N >= 1 works) and a
    1x1 output layer. Receptive field ``1 + (kernel - 1) (2^layers - 1)`` frames, centred: it sees the past and
    the future alike."""

    def __init__(self, num_features: int, outputs: int, *, d: int, layers: int, kernel: int) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(num_features))
        self.register_buffer("std", torch.ones(num_features))
        self.inp = nn.Conv1d(num_features, d, 1)
        self.blocks = nn.ModuleList(
            nn.Conv1d(d, d, kernel, padding=(kernel - 1) // 2 * 2**i, dilation=2**i, padding_mode="replicate")
            for i in range(layers)
        )
        self.norms = nn.ModuleList(nn.GroupNorm(1, d) for _ in range(layers))
        self.out = nn.Conv1d(d, outputs, 1)
        self.receptive_field = 1 + (kernel - 1) * (2**layers - 1)

    def standardize_from(self, feats: np.ndarray) -> None:
        """Sets the standardization to the (M, F) training features' mean and std (at least 1e-3)."""
        self.mean.copy_(torch.from_numpy(feats.mean(0).astype(np.float32)))
        self.std.copy_(torch.from_numpy(np.maximum(feats.std(0), 1e-3).astype(np.float32)))

    def forward(self, feats: Tensor) -> Tensor:
        h = self.inp(((feats - self.mean) / self.std).transpose(1, 2))
        for conv, norm in zip(self.blocks, self.norms, strict=True):
            h = h + conv(nn.functional.gelu(norm(h)))
        return self.out(h).transpose(1, 2)


def resample(x: np.ndarray, fps: float, to_fps: float, frames: int | None = None) -> np.ndarray:
    """(M, ...) the (N, ...) frames `x` at `fps` [1/s] linearly interpolated at `to_fps` from the same start:
    `frames` frames, or where None those within the same time span (at least 2); `x` itself where the rates
    agree (and `frames` is None or N). Past the last frame the last frame holds."""
    n = x.shape[0]
    if abs(fps - to_fps) <= 1e-6 and frames in (None, n):
        return x
    t = np.arange(n) / float(fps)
    m = frames if frames is not None else max(2, int(round(t[-1] * to_fps)) + 1)
    flat = np.asarray(x, np.float64).reshape(n, -1)
    tm = np.arange(m) / float(to_fps)
    return np.stack([np.interp(tm, t, flat[:, c]) for c in range(flat.shape[1])], 1).reshape(m, *x.shape[1:])


def save_folder(directory: str | os.PathLike, name: str, net: nn.Module, config: dict, *, meta: dict,
                overwrite: bool = False) -> Path:
    """Writes ``<name>.safetensors`` and ``config.json`` (``{name: config, "meta": meta}``) atomically."""
    from safetensors.torch import save_file

    from remos_sim.fileio import atomic_path, write_text_atomic

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    with atomic_path(d / f"{name}.safetensors", overwrite=overwrite) as tmp:
        save_file({k: v.contiguous() for k, v in net.state_dict().items()}, str(tmp))
    write_text_atomic(d / "config.json", json.dumps({name: config, "meta": meta}, indent=2), overwrite=overwrite)
    return d


def load_folder(directory: str | os.PathLike, name: str, build, what: str):
    """The network ``build(config_dict)`` of a folder written by :func:`save_folder`, its weights loaded.

    Raises:
      CheckpointError: where the folder, its config or its weights are missing or corrupt (`what` names it).
    """
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    d = Path(directory)
    try:
        net = build(json.loads((d / "config.json").read_text())[name])
        net.load_state_dict(load_file(str(d / f"{name}.safetensors")))
    except FileNotFoundError as e:
        raise CheckpointError(f"{d}: {what} file missing ({e.filename})") from None
    except (json.JSONDecodeError, KeyError, TypeError, RuntimeError, SafetensorError) as e:
        raise CheckpointError(f"{d}: corrupt {what} ({type(e).__name__}: {e})") from None
    return net.eval()
