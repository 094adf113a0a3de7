"""The GPU path of issue 20: train the paper's size with the new options, export, score on DATA/val.

    bash bench/train_gpu.sh DATA OUT                       # CUDA, 9 minutes, d 256 / 6 layers / 4 heads, batch 64
    bash bench/train_gpu.sh DATA OUT --device cpu --max-steps 3 --d-model 32 --layers 1   # a smoke run

Steps (each writes under OUT; the training resumes when the command is run again):
  1. without --max-steps, a probe of 30 steps (OUT/probe) measures steps per second on this device, and
     the run's --max-steps is set so that the cosine LR schedule ends inside the time limit;
  2. ``remos-sim train`` into OUT/run: adaLN conditioning, rotary positions, 40 frames of the actor's
     context on each side of every 20-frame window (5 s in all), cosine LR, no swap augmentation, the weight
     EMA, bf16 autocast on CUDA, checkpoints every 500 steps, stopped by --time-limit (default 9m);
  3. the exported model folder (its weight EMA) in OUT/model;
  4. its metrics on DATA/val (--val-clips clips, --val-samples samples, DDIM --val-steps, fused windows, no
     guidance, with the trivial baselines) in OUT/val.json;
  5. ``bench/bench_mjwarp.py`` on a CUDA device, where the file exists (OUT/mjwarp.json);
  6. OUT/summary.json: steps, wall time, device, parameters, validation MPJPE, what ran.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _train_command(a: argparse.Namespace, out: Path, max_steps: int, bf16: bool) -> list[str]:
    cmd = [sys.executable, "-m", "remos_sim.cli", "train", "--data", str(a.data), "-o", str(out),
           "--device", a.device, "--d-model", str(a.d_model), "--layers", str(a.layers), "--heads", str(a.heads),
           "--batch-size", str(a.batch_size), "--lr", str(a.lr), "--conditioning", "adaln", "--positions", "rope",
           "--context", str(a.context), "--lr-schedule", "cosine", "--warmup-steps", str(min(200, max_steps // 10)),
           "--no-swap", "--window-frame", "--max-steps", str(max_steps), "--time-limit", a.time_limit,
           "--checkpoint-every", str(min(500, max(1, max_steps))), "--quiet"]
    if bf16:
        cmd.append("--bf16")
    if a.threads is not None:
        cmd += ["--threads", str(a.threads)]
    return cmd


def _probe_steps_per_second(a: argparse.Namespace, out: Path, bf16: bool) -> float:
    """Steps per second of this configuration on this device, from a 30-step run (the first 10 left out)."""
    subprocess.run(_train_command(a, out / "probe", 30, bf16), check=True)
    recs = [json.loads(ln) for ln in (out / "probe" / "log.jsonl").read_text().splitlines()]
    t = {r["step"]: r["time"] for r in recs}
    return (max(t) - 10) / max(1e-9, t[max(t)] - t[10])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("data", type=Path, help="data set folder (train/, val/)")
    p.add_argument("out", type=Path, help="output folder (run/, model/, val.json, summary.json)")
    p.add_argument("--device", default=None, help="torch device (default: cuda where available, else cpu)")
    p.add_argument("--max-steps", type=int, default=None, help="optimizer steps (default: probed to fit the time)")
    p.add_argument("--time-limit", default="9m", help="training wall time (default 9m)")
    p.add_argument("--d-model", type=int, default=256)
    p.add_argument("--layers", type=int, default=6)
    p.add_argument("--heads", type=int, default=4)
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--lr", type=float, default=5e-4)
    p.add_argument("--context", type=int, default=40, help="context frames on each side of a window (default 40)")
    p.add_argument("--val-clips", type=int, default=56)
    p.add_argument("--val-samples", type=int, default=3)
    p.add_argument("--val-steps", type=int, default=10)
    p.add_argument("--threads", type=int, default=None)
    a = p.parse_args()

    import torch

    from remos_sim.train.trainer import parse_duration

    a.device = a.device or ("cuda" if torch.cuda.is_available() else "cpu")
    cuda = a.device.startswith("cuda")
    a.out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    max_steps, rate = a.max_steps, None
    plan = a.out / "plan.json"  # the probed length, kept so the same command resumes the same schedule
    if max_steps is None and plan.is_file():
        max_steps, rate = (json.loads(plan.read_text())[k] for k in ("max_steps", "probe_steps_per_second"))
    elif max_steps is None:
        rate = _probe_steps_per_second(a, a.out, cuda)
        max_steps = max(10, int(0.9 * rate * (parse_duration(a.time_limit) - 30.0)))  # 30 s: loading the data
        plan.write_text(json.dumps({"max_steps": max_steps, "probe_steps_per_second": rate}) + "\n")
        print(f"probe: {rate:.2f} steps/s on {a.device}; --max-steps {max_steps}")
    subprocess.run(_train_command(a, a.out / "run", max_steps, cuda), check=True)
    t_train = time.monotonic() - t0

    from remos_sim.eval.evaluate import EvalConfig, evaluate_checkpoint
    from remos_sim.eval.features import load_extractor
    from remos_sim.eval.table import text_table
    from remos_sim.fileio import write_text_atomic
    from remos_sim.motion.clip import load_pair
    from remos_sim.motion.dataset import list_split, spread
    from remos_sim.nn import load_model
    from remos_sim.train.export import export_model, run_summary

    export_model(a.out / "run", a.out / "model", overwrite=True)
    model, meta = load_model(a.out / "model", device=a.device)
    features = REPO / "models" / "features-synth"
    extractor = load_extractor(features) if features.is_dir() else None
    cfg = EvalConfig(samples=a.val_samples, steps=a.val_steps, windows="fuse", guidance="none",
                     max_clips=a.val_clips, baselines=True)
    val_files = list_split(a.data, "val")
    clips = [load_pair(f) for f in spread(val_files, cfg.max_clips)]
    results = evaluate_checkpoint(model, clips, extractor, cfg, name="ReMoS (GPU path)")
    results.update(checkpoint=str(a.out / "model"), data=str(a.data), split="val")
    write_text_atomic(a.out / "val.json", json.dumps(results, indent=2) + "\n", overwrite=True)
    print(text_table(results))

    mjwarp = "skipped: not a CUDA device"
    bench = REPO / "bench" / "bench_mjwarp.py"
    if not bench.is_file():
        mjwarp = "skipped: bench/bench_mjwarp.py missing"
    elif cuda:
        r = subprocess.run([sys.executable, str(bench), "--pair", str(val_files[0]), "--worlds", "64", "--frames", "40",
                            "--device", "cuda:0", "--out", str(a.out / "mjwarp.json")], timeout=300)
        mjwarp = "ran" if r.returncode == 0 else f"failed with exit code {r.returncode}"
    s = run_summary(a.out / "run")
    summary = {"steps": s["steps"], "max_steps": max_steps, "probe_steps_per_second": rate,
               "train_seconds": round(s["train_seconds"], 1), "wall_seconds": round(time.monotonic() - t0, 1),
               "train_and_probe_seconds": round(t_train, 1), "device": a.device, "bf16": cuda,
               "parameters": model.num_parameters(), "val": results["rows"]["ReMoS (GPU path)"],
               "val_losses": s["val_losses"], "mjwarp": mjwarp}
    write_text_atomic(a.out / "summary.json", json.dumps(summary, indent=2, default=str) + "\n", overwrite=True)
    print(json.dumps({k: v for k, v in summary.items() if k != "val"}, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
