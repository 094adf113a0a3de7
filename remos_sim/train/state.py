"""Training-state checkpoints: model, optimizer, LR scheduler, step and RNG, written atomically.

Layout of a run directory::

    RUN_DIR/train_config.json        the TrainConfig and ModelConfig of the run
    RUN_DIR/log.jsonl                one JSON line per step: losses, learning rate, seconds
    RUN_DIR/checkpoints/step_000400/ model.safetensors + config.json (nn.checkpoint.save_model),
                                     optimizer.safetensors (the optimizer's tensors),
                                     ema.safetensors (the weight EMA, where the run keeps one),
                                     state.json (step, epoch, scheduler, optimizer layout, RNG)
    RUN_DIR/last.json                {"step": 400, "dir": "checkpoints/step_000400"}

A checkpoint folder is assembled under a temporary name and renamed when complete; ``last.json``
is replaced atomically afterwards, so a kill at any moment leaves the previous checkpoint usable.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import torch

from remos_sim.errors import CheckpointError
from remos_sim.fileio import write_text_atomic
from remos_sim.train.ema import WeightEMA

LAST = "last.json"
EMA_WEIGHTS = "ema.safetensors"


def _flatten_optimizer(sd: dict) -> tuple[dict[str, torch.Tensor], dict]:
    """An optimizer state dict as {name: tensor} plus a JSON-safe remainder."""
    tensors: dict[str, torch.Tensor] = {}
    scalars: dict[str, dict[str, Any]] = {}
    for pid, st in sd["state"].items():
        for k, v in st.items():
            if isinstance(v, torch.Tensor):
                tensors[f"{pid}.{k}"] = v.detach().contiguous().clone()
            else:
                scalars.setdefault(str(pid), {})[k] = v
    return tensors, {"param_groups": sd["param_groups"], "scalars": scalars}


def _unflatten_optimizer(tensors: dict[str, torch.Tensor], rest: dict) -> dict:
    state: dict[int, dict[str, Any]] = {}
    for name, v in tensors.items():
        pid, k = name.split(".", 1)
        state.setdefault(int(pid), {})[k] = v
    for pid, st in rest.get("scalars", {}).items():
        state.setdefault(int(pid), {}).update(st)
    return {"state": state, "param_groups": rest["param_groups"]}


def save_state(run_dir: str | os.PathLike, *, step: int, model: torch.nn.Module, optimizer: torch.optim.Optimizer,
               scheduler: Any, meta: dict, keep: int = 3, ema: WeightEMA | None = None) -> Path:
    """Writes ``checkpoints/step_XXXXXX`` atomically, points ``last.json`` at it, keeps the newest `keep`.

    With `ema`, its shadow weights go to ``ema.safetensors`` (the model's state-dict keys; the export
    ships them, train.export)."""
    from safetensors.torch import save_file

    from remos_sim.nn.checkpoint import save_model

    run = Path(run_dir)
    ckdir = run / "checkpoints"
    ckdir.mkdir(parents=True, exist_ok=True)
    name = f"step_{step:06d}"
    final = ckdir / name
    tmp = ckdir / f".{name}.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    save_model(tmp, model, meta={**meta, "step": step}, overwrite=True)
    tensors, rest = _flatten_optimizer(optimizer.state_dict())
    save_file(tensors, str(tmp / "optimizer.safetensors"))
    if ema is not None:
        save_file({k: v.detach().cpu().contiguous() for k, v in ema.shadow.items()}, str(tmp / EMA_WEIGHTS))
    state = {
        "step": step,
        "ema_updates": None if ema is None else ema.updates,
        "optimizer": rest,
        "scheduler": scheduler.state_dict() if scheduler is not None else None,
        "torch_rng": torch.get_rng_state().tolist(),
    }
    (tmp / "state.json").write_text(json.dumps(state))
    if final.exists():  # a re-save of the same step (e.g. after a resume at that step)
        shutil.rmtree(final)
    os.replace(tmp, final)
    write_text_atomic(run / LAST, json.dumps({"step": step, "dir": f"checkpoints/{name}"}), overwrite=True)
    olds = sorted(p for p in ckdir.iterdir() if p.is_dir() and p.name.startswith("step_") and p != final)
    for p in olds[: max(0, len(olds) - (keep - 1))]:
        shutil.rmtree(p, ignore_errors=True)
    return final


def last_checkpoint(run_dir: str | os.PathLike) -> Path | None:
    """The folder ``last.json`` points at, or None for a fresh run directory."""
    p = Path(run_dir) / LAST
    if not p.is_file():
        return None
    try:
        d = Path(run_dir) / json.loads(p.read_text())["dir"]
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise CheckpointError(f"{p}: corrupt ({e}); remove it to start the run afresh") from None
    if not d.is_dir():
        raise CheckpointError(f"{p} points at {d}, which does not exist")
    return d


def load_state(ck: Path, *, model: torch.nn.Module, optimizer: torch.optim.Optimizer, scheduler: Any,
               ema: WeightEMA | None = None) -> int:
    """Restores model weights, optimizer, scheduler, RNG (and `ema`, where the checkpoint holds one; else it
    starts from the restored weights) from a checkpoint folder; returns its step."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    try:
        state = json.loads((ck / "state.json").read_text())
        weights = load_file(str(ck / "model.safetensors"))
        opt_t = load_file(str(ck / "optimizer.safetensors"))
    except FileNotFoundError as e:
        raise CheckpointError(f"{ck}: checkpoint file missing ({e.filename})") from None
    except (json.JSONDecodeError, SafetensorError, OSError) as e:
        raise CheckpointError(f"{ck}: corrupt checkpoint ({e})") from None
    try:
        model.load_state_dict(weights)
        optimizer.load_state_dict(_unflatten_optimizer(opt_t, state["optimizer"]))
        if scheduler is not None and state.get("scheduler") is not None:
            scheduler.load_state_dict(state["scheduler"])
        if ema is not None:
            if (ck / EMA_WEIGHTS).is_file():
                ema.load(load_file(str(ck / EMA_WEIGHTS)), state.get("ema_updates") or 0)
            else:  # a run started without an EMA: the average starts here
                ema.reset(model)
    except (RuntimeError, KeyError, ValueError) as e:
        raise CheckpointError(f"{ck}: checkpoint does not fit this run's model ({e})") from None
    torch.set_rng_state(torch.tensor(state["torch_rng"], dtype=torch.uint8))
    return int(state["step"])
