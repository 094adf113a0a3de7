"""Export of a training run's checkpoint as a plain model folder (what ``models/remos-synth`` ships)."""

from __future__ import annotations

import json
import os
from pathlib import Path

from remos_sim.errors import CheckpointError
from remos_sim.train.state import last_checkpoint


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


def export_model(run_dir: str | os.PathLike, out_dir: str | os.PathLike, *, overwrite: bool = False) -> Path:
    """Writes the run's last checkpoint to `out_dir` as ``model.safetensors`` + ``config.json`` (no training state)."""
    from remos_sim.nn import load_model, save_model

    ck = last_checkpoint(run_dir)
    if ck is None:
        raise CheckpointError(f"{run_dir}: no checkpoint to export")
    model, meta = load_model(ck)
    summary = run_summary(run_dir, upto_step=int(meta["step"]))
    meta = {**meta, "exported_from": str(ck), "steps": summary["steps"],
            "train_seconds": round(summary["train_seconds"], 1)}
    return save_model(out_dir, model, meta=meta, overwrite=overwrite)
