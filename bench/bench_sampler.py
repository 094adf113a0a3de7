"""Benchmark: DDPM (all T = 500 steps) against the fast DDIM sampler, side by side in one run.

2 s clips (40 frames at 20 fps), body and hands, the same checkpoint, seed and guidance for both.
Prints, per sampler: seconds per clip, the speed ratio, MPJPE [mm] (all joints, body, fingers) of
sample 0 against the ground-truth reactor, and the process's peak memory. Writes JSON and Markdown.

  python bench/bench_sampler.py --checkpoint models/remos-synth --data DATA_DIR --clips 4

Clips come from DATA_DIR/test (evenly spaced over its files, the 40 frames in the middle of each),
or, without --data, from the synthetic generator.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import sys
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far [MiB] (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def load_clips(data: str | None, n: int, frames: int):
    from remos_sim.motion.dataset import list_split, spread

    if data:
        from remos_sim.motion.clip import load_pair

        files = list_split(data, "test")
        clips = [load_pair(p) for p in files]
    else:
        from remos_sim.synth.generate import SynthConfig, generate_clip

        fams = ("handshake", "high_five", "push", "dance", "spar", "pull", "shadow_walk")
        clips = [generate_clip(fams[i % len(fams)], 900_000 + i, SynthConfig(seconds=frames / 20.0 + 0.5))
                 for i in range(n)]
    clips = [c for c in clips if c.num_frames >= frames and c.reactor is not None]
    if not clips:
        sys.exit(f"no test clip has {frames} frames")
    # evenly spaced over the (name-sorted, so family-grouped) files; the window in the middle of each
    # clip, where the interaction happens (the first frames are mostly the approach)
    pick = spread(clips, n)
    out = []
    for c in pick:
        s = (c.num_frames - frames) // 2
        out.append(c.replace(actor=c.actor[s:s + frames], reactor=c.reactor[s:s + frames], extras={}))
    return out


def mpjpe_mm(pred: np.ndarray, gt: np.ndarray, idx=slice(None)) -> float:
    return float(np.linalg.norm(pred[:, idx] - gt[:, idx], axis=-1).mean() * 1000.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=str(REPO / "models" / "remos-synth"))
    ap.add_argument("--data", default=None, help="data set folder (its test split); default: generated clips")
    ap.add_argument("--clips", type=int, default=4)
    ap.add_argument("--frames", type=int, default=40, help="frames per clip (40 = 2 s at 20 fps)")
    ap.add_argument("--fast-steps", type=int, nargs="+", default=[25], help="DDIM step counts (first: the headline)")
    ap.add_argument("--guidance", choices=("none", "spatial"), default="spatial")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default 1; see the notes)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(REPO / "bench" / "results_sampler"))
    args = ap.parse_args()

    from remos_sim.fileio import write_text_atomic
    from remos_sim.guidance import SpatialGuidance
    from remos_sim.nn.checkpoint import load_model
    from remos_sim.sampling import SampleConfig, synthesize_clip

    torch.set_num_threads(args.threads)
    model, meta = load_model(args.checkpoint)
    clips = load_clips(args.data, args.clips, args.frames)
    sk = model.skeleton
    guidance = [SpatialGuidance(threshold=model.config.mask_threshold)] if args.guidance == "spatial" else []
    samplers = {"ddpm": SampleConfig(sampler="ddpm")}
    for k in args.fast_steps:
        samplers[f"ddim-{k}"] = SampleConfig(sampler="ddim", steps=k)
    rss0 = peak_rss_mb()
    # warm-up (first-call allocations, kernel selection) outside the timings
    synthesize_clip(clips[0], model, SampleConfig(steps=2), guidance=guidance, seed=args.seed)
    rows = {}
    for name, cfg in samplers.items():
        times, err, err_b, err_h = [], [], [], []
        for c in clips:
            t0 = time.perf_counter()
            out = synthesize_clip(c, model, cfg, guidance=guidance, seed=args.seed)
            times.append(time.perf_counter() - t0)
            err.append(mpjpe_mm(out[0], c.reactor))
            err_b.append(mpjpe_mm(out[0], c.reactor, sk.body_indices))
            if sk.has_hands:
                err_h.append(mpjpe_mm(out[0], c.reactor, sk.hand_indices))
        rows[name] = {
            "steps": model.config.T if cfg.sampler == "ddpm" else cfg.steps,
            "seconds_per_clip": float(np.mean(times)),
            "seconds_per_clip_each": [round(t, 3) for t in times],
            "mpjpe_mm": float(np.mean(err)),
            "mpjpe_body_mm": float(np.mean(err_b)),
            "mpjpe_hands_mm": float(np.mean(err_h)) if err_h else None,
        }
    ddpm, fast = rows["ddpm"], rows[f"ddim-{args.fast_steps[0]}"]
    result = {
        "checkpoint": str(args.checkpoint),
        "checkpoint_meta": {k: meta.get(k) for k in ("steps", "wall_time_s", "data") if k in meta},
        "model": {"window": model.config.window, "d_model": model.config.body.d_model,
                  "layers": model.config.body.layers, "parameters": model.num_parameters()},
        "clip_names": [str(c.meta.get("family", "?")) + "_" + str(c.meta.get("seed", "?")) for c in clips],
        "clips": len(clips), "frames": args.frames, "fps": clips[0].fps, "samples": 1,
        "guidance": args.guidance, "threads": args.threads, "seed": args.seed,
        "machine": f"{platform.processor() or platform.machine()}, {torch.get_num_threads()} torch thread(s), "
                   f"torch {torch.__version__}",
        "samplers": rows,
        "speedup": ddpm["seconds_per_clip"] / fast["seconds_per_clip"],
        "mpjpe_rel_change": fast["mpjpe_mm"] / ddpm["mpjpe_mm"] - 1.0,
        "peak_rss_mb": peak_rss_mb(),
        "peak_rss_before_sampling_mb": rss0,
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
    }
    lines = [
        f"# Sampler benchmark: {len(clips)} clips of {args.frames} frames ({args.frames / clips[0].fps:.1f} s), "
        f"body and hands, guidance {args.guidance}, {args.threads} thread(s)",
        "",
        "| sampler | steps | s / clip | ratio | MPJPE [mm] | body [mm] | fingers [mm] |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in rows.items():
        h = f"{r['mpjpe_hands_mm']:.1f}" if r["mpjpe_hands_mm"] is not None else "-"
        lines.append(f"| {name} | {r['steps']} | {r['seconds_per_clip']:.2f} | "
                     f"{ddpm['seconds_per_clip'] / r['seconds_per_clip']:.1f}x | {r['mpjpe_mm']:.1f} | "
                     f"{r['mpjpe_body_mm']:.1f} | {h} |")
    lines += ["", f"speed-up {result['speedup']:.1f}x; MPJPE change of the fast sampler "
              f"{100 * result['mpjpe_rel_change']:+.1f} %; peak memory {result['peak_rss_mb']:.0f} MiB (process RSS)",
              f"checkpoint {args.checkpoint}; command: `{result['command']}`"]
    text = "\n".join(lines)
    print(text)
    out = Path(args.out)  # write_text_atomic makes its folder
    write_text_atomic(out.with_suffix(".json"), json.dumps(result, indent=2) + "\n", overwrite=True)
    write_text_atomic(out.with_suffix(".md"), text + "\n", overwrite=True)


if __name__ == "__main__":
    main()
