"""Export of a training run's checkpoint as a plain model folder (what ``models/remos-synth`` ships)."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

from remos_sim.errors import CheckpointError
from remos_sim.resources import portable_paths
from remos_sim.train.state import EMA_WEIGHTS, last_checkpoint


def run_summary(run_dir: str | os.PathLike, upto_step: int | None = None) -> dict:
    """Steps, wall time [s] (summed over resumed invocations) and last losses of a run, from its log
    (only its records up to `upto_step` where given, e.g. the step of the exported checkpoint)."""
    run = Path(run_dir)
    log = run / "log.jsonl"
    if not log.is_file():
        raise CheckpointError(f"{run}: no log.jsonl; not a training run directory")
    recs = [json.loads(ln) for ln in log.read_text().splitlines() if ln.strip()]
    if upto_step is not None:
        recs = [r for r in recs if r["step"] <= upto_step]
    wall, seg_max, prev = 0.0, 0.0, -1.0
    for r in recs:
        if r["time"] < prev:  # a new invocation (resume) restarts the clock
            wall += seg_max
            seg_max = 0.0
        seg_max = max(seg_max, r["time"])
        prev = r["time"]
    wall += seg_max
    vals = [r for r in recs if "val_loss" in r]
    cfg = json.loads((run / "train_config.json").read_text())
    return {"steps": recs[-1]["step"] if recs else 0, "train_seconds": wall, "last": recs[-1] if recs else {},
            "val_losses": [(r["step"], r["val_loss"]) for r in vals], "config": cfg}


def export_model(run_dir: str | os.PathLike, out_dir: str | os.PathLike, *, average: int = 1,
                 overwrite: bool = False) -> Path:
    """Writes the run's last checkpoint to `out_dir` as ``model.safetensors`` + ``config.json`` (no training
    state): its weight EMA where it holds one (train.ema), else its weights; with ``average = K > 1``, the
    uniform average of the weights of its last K checkpoints instead.

    Averaging the iterates of a run (stochastic weight averaging, Izmailov et al. 2018) stands in for the
    EMA in runs that kept none: both smooth out the noise of the last steps of a short, high-learning-rate
    training. The normalization statistics and integer buffers are the last checkpoint's. Absolute paths
    in the metadata become repository-relative (or file names: :func:`remos_sim.resources.portable_paths`).
    """
    from safetensors.torch import load_file

    from remos_sim.nn import load_model, save_model

    ck = last_checkpoint(run_dir)
    if ck is None:
        raise CheckpointError(f"{run_dir}: no checkpoint to export")
    if average < 1:
        raise CheckpointError(f"average must be >= 1 checkpoint, got {average}")
    model, meta = load_model(ck)
    summary = run_summary(run_dir, upto_step=int(meta["step"]))
    meta = {**meta, "exported_from": str(ck), "steps": summary["steps"],
            "train_seconds": round(summary["train_seconds"], 1), "weights": "last"}
    if average == 1 and (ck / EMA_WEIGHTS).is_file():
        model.load_state_dict({**model.state_dict(), **load_file(str(ck / EMA_WEIGHTS))})
        meta["weights"] = "ema"
    if average > 1:
        meta["weights"] = f"average of {average}"
        cks = sorted(p for p in ck.parent.iterdir() if p.is_dir() and p.name.startswith("step_") and p <= ck)
        if len(cks) < average:
            raise CheckpointError(f"{run_dir}: {len(cks)} checkpoint(s) kept, fewer than the {average} to average")
        cks = cks[-average:]
        average_weights(model, cks)
        meta["averaged_checkpoints"] = [c.name for c in cks]
    # A shipped checkpoint names no folder of the machine that trained it (data, --init-from).
    return save_model(out_dir, model, meta=portable_paths(meta), overwrite=overwrite)


def average_weights(model, checkpoints: Sequence[str | os.PathLike]):
    """`model` (in place, and returned) with the uniform average of the checkpoints' weights; the
    normalization statistics and integer buffers stay the model's."""
    from remos_sim.nn import load_model

    states = [load_model(c)[0].state_dict() for c in checkpoints]
    own = model.state_dict()
    avg = {k: (sum(sd[k].double() for sd in states) / len(states)).to(v.dtype)
           if v.is_floating_point() and k not in ("mean", "std") else v for k, v in own.items()}
    model.load_state_dict(avg)
    return model
