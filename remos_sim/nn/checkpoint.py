"""Model checkpoints: ``model.safetensors`` (weights and standardization) + ``config.json``.

A checkpoint is a directory. ``config.json`` holds ``{"format", "model": ModelConfig.to_dict(),
"meta": {...}}``; ``model.safetensors`` the state dict. Both are written atomically; no pickles.
Training state (optimizer, step, RNG) is the trainer's and lives beside it in the run directory.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch

from remos_sim.errors import CheckpointError, RemosError
from remos_sim.fileio import atomic_path, check_output, write_text_atomic
from remos_sim.nn.cascade import ReMoS, build_model
from remos_sim.nn.config import ModelConfig
from remos_sim.resources import shipped_path

FORMAT = "remos-sim-model/1"
SHIPPED_CHECKPOINT = shipped_path("models", "remos-synth")  # used without --checkpoint
WEIGHTS = "model.safetensors"
CONFIG = "config.json"


def _model_dir(path: str | os.PathLike) -> Path:
    """A checkpoint directory from the directory itself, either of its two files, or a training run
    directory (its ``last.json`` names the latest checkpoint)."""
    p = Path(path)
    if p.name in (WEIGHTS, CONFIG):
        return p.parent
    last = p / "last.json"
    if not (p / CONFIG).exists() and last.is_file():
        try:
            return p / json.loads(last.read_text())["dir"]
        except (json.JSONDecodeError, KeyError, TypeError, UnicodeDecodeError) as e:
            raise CheckpointError(f"{last}: not a valid pointer to the last checkpoint ({e})") from None
    return p


def save_model(path: str | os.PathLike, model: ReMoS, *, meta: dict[str, Any] | None = None,
               overwrite: bool = False) -> Path:
    """Writes `model` to the checkpoint directory `path` (created); returns the directory.

    Raises:
      OutputExistsError: if the directory already holds a checkpoint and `overwrite` is false.
    """
    from safetensors.torch import save_file

    d = _model_dir(path)
    check_output(d / WEIGHTS, overwrite=overwrite)
    check_output(d / CONFIG, overwrite=overwrite)
    d.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().to("cpu").contiguous().clone() for k, v in model.state_dict().items()}
    with atomic_path(d / WEIGHTS, overwrite=overwrite) as tmp:
        save_file(state, str(tmp), metadata={"format": FORMAT})
    doc = {"format": FORMAT, "model": model.config.to_dict(), "meta": meta or {}}
    write_text_atomic(d / CONFIG, json.dumps(doc, indent=2, default=str) + "\n", overwrite=overwrite)
    return d


def resolve(path: str | os.PathLike) -> Path:
    """The checkpoint directory that `path` names (see :func:`load_model`)."""
    return _model_dir(path)


def read_config(path: str | os.PathLike) -> tuple[ModelConfig, dict[str, Any]]:
    """The (ModelConfig, meta) of a checkpoint directory, without loading the weights."""
    d = _model_dir(path)
    f = d / CONFIG
    if not d.is_dir() or not f.is_file():
        raise CheckpointError(f"{d}: no checkpoint here (expected a directory with {CONFIG} and {WEIGHTS})")
    try:
        doc = json.loads(f.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise CheckpointError(f"{f}: not valid JSON ({e})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or "model" not in doc:
        found = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise CheckpointError(f"{f}: expected a {FORMAT!r} model config, found format {found!r}")
    try:
        config = ModelConfig.from_dict(doc["model"])
        config.resolve_skeleton()
    except RemosError as e:
        raise CheckpointError(f"{f}: {e}") from None
    return config, dict(doc.get("meta") or {})


def load_model(path: str | os.PathLike, *, device: str | torch.device = "cpu") -> tuple[ReMoS, dict[str, Any]]:
    """Loads a checkpoint; returns the model in eval mode and its meta dict.

    `path` is a checkpoint directory, one of its two files, or a training run directory (the latest
    checkpoint that its ``last.json`` names).

    Raises:
      CheckpointError: for a missing directory or file, a corrupt file, or weights that do not fit
        the configuration.
    """
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    d = _model_dir(path)
    config, meta = read_config(d)
    w = d / WEIGHTS
    if not w.is_file():
        raise CheckpointError(f"{d}: missing {WEIGHTS}")
    try:
        state = load_file(str(w), device="cpu")
    except (SafetensorError, OSError, ValueError, RuntimeError) as e:
        raise CheckpointError(f"{w}: not a readable safetensors file ({e})") from None
    model = build_model(config)
    expected = model.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    if missing or unexpected:
        raise CheckpointError(
            f"{w}: weights do not fit the config: missing {missing[:5]}{'...' if len(missing) > 5 else ''}, "
            f"unexpected {unexpected[:5]}{'...' if len(unexpected) > 5 else ''}"
        )
    bad = [k for k in expected if tuple(expected[k].shape) != tuple(state[k].shape)]
    if bad:
        k = bad[0]
        raise CheckpointError(f"{w}: tensor {k} has shape {tuple(state[k].shape)}, the config needs "
                              f"{tuple(expected[k].shape)}")
    nonfinite = [k for k, v in state.items() if v.is_floating_point() and not torch.isfinite(v).all()]
    if nonfinite:
        raise CheckpointError(f"{w}: tensors hold NaN or infinity: {nonfinite[:5]}")
    model.load_state_dict(state)
    return model.to(device).eval(), meta
