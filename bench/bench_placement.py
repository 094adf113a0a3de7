"""Where the sampled reactor starts: its root at a clip's first frame against the real one's (issue 20's context).

    python bench/bench_placement.py --data data/synth_real_ub
    python bench/bench_placement.py --data data/synth_real_ub --checkpoint models/remos-synth --checkpoint runs/next
    python bench/bench_placement.py --data data/synth_real_ub --placement none --placement predicted --placement real

A reactor that stands at the meeting place from the first frame, instead of walking up with the actor, shows
here first: the first frame is where the window sees least of the interaction to come. For every k-th clip of
``--split`` (``--clips`` in all, every family), each ``--checkpoint`` samples the body stage of the whole clip
(DDIM ``--steps``, fused windows, ``--samples`` per clip, seed 0; no guidance but, for each ``--placement``, the
placement guidance of that plan: ``predicted``, ``real`` (the oracle) or ``none``) and the bench measures the
horizontal distance [m] between the sampled and the real reactor's root at frame 0, the pelvis gap to the actor
there (sampled and real), the root error over all frames and the body MPJPE; means with 95 % bootstrap
intervals over the clips.

Reference: what the actor's motion alone tells of that place. A ridge regression (float64, lambda 1e-2) from the
actor's root path and hip line (every 4th frame, in the actor's first-frame heading frame) to the real reactor's
frame-0 root, fitted on the first frames of the train split, scored on the same clips: over the model's window
alone (the first W frames), and over the window and the following ``--context`` frames (what a body stage with
that context sees of the future). A mean estimator's error, and sqrt(2) times it: the error of a sampler whose
draws scatter about the probe's estimate as the real reactors do (two independent draws from one distribution).
The probe is linear: the best estimator from the same motion errs no more than it, and a model may place better.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "bench"))

from _report import add_report_arguments, check_report, checkpoint_dir, command_line, write_report  # noqa: E402

from remos_sim.guidance.placement import PLACEMENT_GAMMA  # noqa: E402

PROBE_STRIDE = 4  # [frames] between the probe's actor samples
PROBE_RIDGE = 1e-2


def heading_frame(clip) -> tuple[np.ndarray, np.ndarray]:
    """The actor's first-frame root (2,) [m] and the (2, 2) turn that takes world directions into its heading
    frame (+X: where it faces, +Y: its left; :func:`remos_sim.motion.normalize.facing_yaw` of that frame)."""
    from remos_sim.motion.normalize import facing_yaw

    x = np.asarray(clip.actor, np.float64)
    yaw = float(facing_yaw(x[:1], clip.skeleton))
    c, s = np.cos(yaw), np.sin(yaw)
    return x[0, 0, :2], np.array([[c, s], [-s, c]])


def probe_features(clip, frames: int) -> np.ndarray:
    """(F,) the actor's root path and hip line over its first `frames` frames, every PROBE_STRIDE-th, in its
    first-frame heading frame, and a constant."""
    from remos_sim.motion.normalize import hip_joints

    x = np.asarray(clip.actor, np.float64)[:frames:PROBE_STRIDE]
    origin, turn = heading_frame(clip)
    left, right = hip_joints(clip.skeleton)
    path = (x[:, 0, :2] - origin) @ turn.T
    hips = (x[:, left, :2] - x[:, right, :2]) @ turn.T
    return np.concatenate([path.ravel(), hips.ravel(), [1.0]])


def probe_target(clip) -> np.ndarray:
    """(2,) the real reactor's frame-0 root in the actor's first-frame heading frame [m]."""
    origin, turn = heading_frame(clip)
    return (np.asarray(clip.reactor[0, 0, :2], np.float64) - origin) @ turn.T


def probe_errors(train, test, frames: int) -> np.ndarray:
    """(len(test),) the ridge probe's frame-0 root error [m] on `test` clips, fitted on `train` clips."""
    X = np.stack([probe_features(c, frames) for c in train])
    Y = np.stack([probe_target(c) for c in train])
    W = np.linalg.solve(X.T @ X + PROBE_RIDGE * np.eye(X.shape[1]), X.T @ Y)
    Xt = np.stack([probe_features(c, frames) for c in test])
    return np.linalg.norm(Xt @ W - np.stack([probe_target(c) for c in test]), axis=-1)


def sampled_placement(model, clips, *, samples: int, steps: int, placement: str = "none", predictor=None,
                      gamma: float = PLACEMENT_GAMMA) -> dict[str, np.ndarray]:
    """Per clip, means over `samples`: the frame-0 root error [m], the sampled frame-0 pelvis gap [m], the root
    error over all frames [m] and the body MPJPE over all frames [mm] against the real reactor; with the
    placement guidance of a `placement` plan (:func:`remos_sim.sampling.placement_plan`) unless ``none``."""
    from remos_sim.guidance import guidance_terms
    from remos_sim.sampling import SampleConfig, placement_plan, synthesize

    out: dict[str, list] = {"error_m": [], "gap_m": [], "root_error_m": [], "mpjpe_mm": []}
    jb = len(model.skeleton.body_indices)
    for c in clips:
        terms = guidance_terms("none", mask_threshold=model.config.mask_threshold, placement_gamma=gamma,
                               placement=placement_plan(c, placement, predictor_dir=predictor))
        x = synthesize(c.actor, model, SampleConfig(samples=samples, steps=steps), seed=0, body_only=True,
                       guidance=terms)
        root = np.linalg.norm(x[:, :, 0, :2] - c.reactor[None, :, 0, :2], axis=-1)  # (S, N)
        out["error_m"].append(root[:, 0].mean())
        out["gap_m"].append(np.linalg.norm(x[:, 0, 0, :2] - c.actor[0, 0, :2], axis=-1).mean())
        out["root_error_m"].append(root.mean())
        out["mpjpe_mm"].append(1e3 * np.linalg.norm(x[:, :, :jb] - c.reactor[None, :, :jb], axis=-1).mean())
    return {k: np.asarray(v) for k, v in out.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", action="append", default=None,
                    help="model folder (repeatable; default models/remos-synth)")
    ap.add_argument("--data", required=True, help="synthetic data folder (train/ for the probe, --split to score)")
    ap.add_argument("--split", default="val")
    ap.add_argument("--clips", type=int, default=70, help="every k-th clip of the split, this many in all")
    ap.add_argument("--samples", type=int, default=2)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--context", type=int, default=40, help="[frames] of the actor after the window the probe sees")
    ap.add_argument("--placement", action="append", default=None, choices=("none", "predicted", "real"),
                    help="placement guidance plan (repeatable: a row each; default none)")
    ap.add_argument("--placement-predictor", default=None, help="placement predictor folder (default: the shipped)")
    ap.add_argument("--placement-gamma", type=float, default=PLACEMENT_GAMMA)
    ap.add_argument("--threads", type=int, default=2)
    add_report_arguments(ap, "bench/results/placement")
    args = ap.parse_args(argv)

    import torch

    from remos_sim.errors import RemosError
    from remos_sim.eval.metrics import bootstrap_mean
    from remos_sim.motion.clip import load_pair
    from remos_sim.motion.dataset import list_split
    from remos_sim.nn.checkpoint import load_model

    torch.set_num_threads(args.threads)
    try:
        check_report(args.out, overwrite=args.overwrite)
        ckpts = {name: checkpoint_dir(name) for name in (args.checkpoint or ["models/remos-synth"])}
        paths = list_split(args.data, args.split)
        clips = [load_pair(p) for p in paths[:: max(1, len(paths) // args.clips)][: args.clips]]
        train = [load_pair(p) for p in list_split(args.data, "train")]
    except RemosError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    models = {name: load_model(path)[0] for name, path in ckpts.items()}
    window = min(m.window for m in models.values())
    frames = min(c.num_frames for c in clips + train)
    rows = {}
    for name, model in models.items():
        for source in args.placement or ["none"]:
            r = sampled_placement(model, clips, samples=args.samples, steps=args.steps, placement=source,
                                  predictor=args.placement_predictor, gamma=args.placement_gamma)
            label = f"`{name}`, sampled" + ("" if source == "none" else f", placement guidance ({source})")
            rows[label] = {k: bootstrap_mean(v) for k, v in r.items()}
    real_gap = bootstrap_mean(np.asarray([np.linalg.norm(c.reactor[0, 0, :2] - c.actor[0, 0, :2]) for c in clips]))
    probes = {}
    for label, n in ((f"the window ({window} frames)", window),
                     (f"the window and {args.context} frames after it", min(window + args.context, frames))):
        e = probe_errors(train, clips, n)
        probes[label] = {"error_m": bootstrap_mean(e), "sampler_error_m": bootstrap_mean(np.sqrt(2.0) * e)}

    def cell(m):
        return f"{m[0]:.2f} [{m[1]:.2f}, {m[2]:.2f}]"

    lines = ["# Where the sampled reactor starts (frame 0)", "", f"`{command_line('bench_placement.py', argv)}`", "",
             f"{len(clips)} clips of `{args.data}` {args.split} (every family), {args.samples} samples each, DDIM "
             f"{args.steps}, fused windows, body stage, no guidance but the placement guidance named "
             f"(gamma {args.placement_gamma:g}). Means over the clips [95 % bootstrap interval].", "",
             "| reactor | frame-0 root error [m] | frame-0 pelvis gap to the actor [m] | root error, all frames [m] "
             "| body MPJPE, all frames [mm] |", "|---|---|---|---|---|"]
    for label, r in rows.items():
        lines.append(f"| {label} | {cell(r['error_m'])} | {cell(r['gap_m'])} | {cell(r['root_error_m'])} | "
                     f"{r['mpjpe_mm'][0]:.0f} [{r['mpjpe_mm'][1]:.0f}, {r['mpjpe_mm'][2]:.0f}] |")
    lines.append(f"| the real reactor | - | {cell(real_gap)} | - | - |")
    lines += ["", f"Ridge probe from the actor's motion (fitted on the {len(train)} train clips' first frames):", "",
              "| the probe sees | mean estimator's error [m] | x sqrt(2): a sampler scattered about it [m] |",
              "|---|---|---|"]
    for label, p in probes.items():
        lines.append(f"| {label} | {cell(p['error_m'])} | {cell(p['sampler_error_m'])} |")
    md = "\n".join(lines) + "\n"
    result = {"settings": {**{k: v for k, v in vars(args).items() if k not in ("out", "overwrite", "quiet")},
                           "clips_scored": len(clips), "train_clips": len(train)},
              "sampled": {k: {m: list(v) for m, v in r.items()} for k, r in rows.items()},
              "real_gap_m": list(real_gap), "probe": {k: {m: list(v) for m, v in p.items()} for k, p in probes.items()}}
    write_report(args.out, result, md, overwrite=args.overwrite, quiet=args.quiet)
    return 0


if __name__ == "__main__":
    sys.exit(main())
