"""Training the placement predictor (:mod:`remos_sim.nn.placement`) on a data set's pairs.

  python -m remos_sim.train.placement --data data/synth_real_ub -o models/placement-synth --steps 6000

Trains on ``DATA/train`` (whole clips and crops of them, left/right mirroring, the actor's posture jittered as
the touch predictor's is), measures on ``DATA/val`` how far the predicted mean places the reactor's root from
the real one's (at the first frame and over all frames, 95 % bootstrap intervals over clips) and how often
the real offset lies within the predicted spread, and writes the folder with a model card.
"""

from __future__ import annotations

import dataclasses
import os
import platform
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from remos_sim.fileio import write_text_atomic
from remos_sim.motion.augment import PostureJitter, jitter_posture, mirror_joints
from remos_sim.motion.clip import PairClip
from remos_sim.nn.placement import (
    PlacementConfig,
    PlacementNet,
    PlacementPredictor,
    actor_heading,
    default_placement_dir,
    gaussian_nll,
    heading_offsets,
    placement_features,
    save_placement,
)
from remos_sim.train.touch import DEFAULT_POSTURE, crop_batch, predictor_main


def _examples(clips: Sequence[PairClip]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(actor joints (N, J, 3) [m], target offsets (N, 2) [m]) of every clip and of its mirror image."""
    out = []
    for c in clips:
        for a, r in ((c.actor, c.reactor), (mirror_joints(c.actor, c.skeleton), mirror_joints(c.reactor, c.skeleton))):
            a = np.asarray(a, np.float64)
            out.append((a, heading_offsets(a, r, actor_heading(a, c.skeleton, c.fps))))
    return out


def train_placement(clips: Sequence[PairClip], *, steps: int = 6000, batch: int = 32, lr: float = 2e-3,
                    seed: int = 0, posture: PostureJitter | None = DEFAULT_POSTURE) -> tuple[PlacementNet, dict]:
    """Trains a :class:`PlacementNet` with :func:`gaussian_nll`: half the batch whole clips, half crops of
    40 frames up to the whole (the offsets stay those of the whole clip: a crop sees less of the actor, not
    another reactor); each with a fresh :class:`~remos_sim.motion.augment.PostureJitter` draw (None: none)."""
    data = _examples(clips)
    skeleton, fps = clips[0].skeleton, float(clips[0].fps)
    rng = np.random.default_rng(seed)

    def features(x: np.ndarray) -> np.ndarray:
        if posture is not None:
            x = jitter_posture(x, skeleton, **posture.draw(rng))
        return placement_features(x, skeleton)

    cfg = PlacementConfig(num_features=placement_features(data[0][0][:2], skeleton).shape[1], fps=fps)
    torch.manual_seed(seed)
    net = PlacementNet(cfg)
    net.standardize_from(np.concatenate([features(x) for x, _ in data[:: max(1, len(data) // 500)]]))
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    t0 = time.time()
    n_min = min(x.shape[0] for x, _ in data)
    for step in range(steps):
        L = n_min if step % 2 == 0 else int(rng.integers(min(40, n_min), n_min + 1))
        xb, yb = crop_batch(data, L, batch, rng, features)
        loss = gaussian_nll(*net(xb), yb)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    net.eval()
    return net, {"steps": steps, "batch": batch, "lr": lr, "seed": seed, "final_loss": float(loss.detach()),
                 "seconds": time.time() - t0,
                 "posture_jitter": None if posture is None else dataclasses.asdict(posture)}


def _interval(x: np.ndarray) -> list[float]:
    from remos_sim.eval.metrics import bootstrap_mean

    m, lo, hi = bootstrap_mean(np.asarray(x, np.float64))
    return [float(m), float(lo), float(hi)]


def placement_scores(pred: PlacementPredictor, clips: Sequence[PairClip]) -> dict:
    """The predicted mean's root error against the real reactor's [m] at frame 0 and over all frames (means with
    95 % bootstrap intervals over clips), the share of (frame, axis) offsets within the predicted spread
    (a calibrated Gaussian: 0.68), pooled and per family."""
    rows: dict[str, list[tuple[float, float, float]]] = {}
    for c in clips:
        mean, spread = pred.predict(c.actor, c.skeleton, c.fps)
        true = heading_offsets(c.actor, c.reactor, actor_heading(c.actor, c.skeleton, c.fps))
        err = np.linalg.norm(mean - true, axis=-1)  # the heading frame turns, so the error is the world's
        inside = float((np.abs(mean - true) <= spread).mean())
        rows.setdefault(str(c.meta.get("family", "?")), []).append((float(err[0]), float(err.mean()), inside))

    def score(r: list) -> dict:
        a = np.asarray(r)
        return {"frame0_m": _interval(a[:, 0]), "all_frames_m": _interval(a[:, 1]),
                "within_spread": float(a[:, 2].mean()), "clips": len(a)}

    return {"pooled": score([x for r in rows.values() for x in r]),
            "by_family": {f: score(r) for f, r in sorted(rows.items())}}


def build_placement(data_dir: str | os.PathLike, out_dir: str | os.PathLike, *, steps: int = 6000, seed: int = 0,
                    max_clips: int | None = None, posture: PostureJitter | None = DEFAULT_POSTURE,
                    overwrite: bool = False) -> dict:
    """Trains on ``DATA/train``, scores ``DATA/val``, writes the folder and its model card."""
    from remos_sim.motion.dataset import list_split, load_pair, spread

    t0 = time.time()
    train = [load_pair(p) for p in spread(list_split(data_dir, "train"), max_clips)]
    val = [load_pair(p) for p in list_split(data_dir, "val")]
    net, stats = train_placement(train, steps=steps, seed=seed, posture=posture)
    stats["val"] = placement_scores(PlacementPredictor(net), val)
    meta = {"data": Path(data_dir).name, "train_clips": len(train), "val_clips": len(val), "stats": stats,
            "seconds": time.time() - t0,
            "machine": f"{platform.machine()} {os.cpu_count()} cores, torch {torch.__version__}"}
    save_placement(out_dir, net, meta=meta, overwrite=overwrite)
    params = sum(p.numel() for p in net.parameters())
    v = stats["val"]
    fmt = lambda m: f"{m[0]:.2f} [{m[1]:.2f}, {m[2]:.2f}]"  # noqa: E731
    rows = [f"| {f} | {fmt(s['frame0_m'])} | {fmt(s['all_frames_m'])} | {s['within_spread']:.2f} | {s['clips']} |"
            for f, s in v["by_family"].items()]
    p = v["pooled"]
    lines = [
        "# Placement predictor (placement-synth)", "",
        "Tells the placement guidance where the reactor stands: a temporal convolution network",
        f"({params:,} parameters, {net.cfg.layers} dilated residual blocks of {net.cfg.d} channels, centred",
        f"receptive field {net.receptive_field} frames) maps the actor's root height and velocity, turn rate and the",
        f"places of {', '.join(net.cfg.joints)} (each frame in its own heading frame) to the reactor's root offset",
        "from the actor's at every frame, in the actor's heading frame, as a Gaussian per axis (mean and spread).",
        "It sees the actor only.",
        "",
        f"- Data: `{meta['data']}` (`remos-sim synth`), train split ({len(train)} clips and their mirror images);",
        f"  validation: {len(val)} clips.",
        f"- Training: Gaussian negative log-likelihood, AdamW, one-cycle LR {stats['lr']}, batch {stats['batch']},",
        f"  {steps} steps, whole clips and crops of 40 frames up to the whole; {stats['seconds']:.0f} s on",
        f"  {meta['machine']}.",
        "- Posture jitter in training: " + ("none" if posture is None else
                                            ", ".join(f"{k} {v}" for k, v in dataclasses.asdict(posture).items())
                                            + " (uniform, a fresh draw per crop)") + ".",
        f"- Validation ({p['clips']} clips; the predicted mean's root error against the real reactor's [m], 95 %",
        f"  bootstrap intervals over clips): frame 0 {fmt(p['frame0_m'])}, all frames {fmt(p['all_frames_m'])};",
        f"  offsets within the predicted spread: {p['within_spread']:.2f} of (frame, axis) values (calibrated: 0.68).",
        "",
        "| family | frame-0 error [m] | all frames [m] | within spread | clips |",
        "|---|---|---|---|---|",
        *rows,
        "",
        "Made by:",
        "",
        "```",
        f"python -m remos_sim.train.placement --data {data_dir} -o {out_dir} --steps {steps} --seed {seed}"
        + (" --no-posture-jitter" if posture is None else ""),
        "```",
        "",
    ]
    write_text_atomic(Path(out_dir) / "MODEL_CARD.md", "\n".join(lines), overwrite=True)
    return meta


def _main(argv: Sequence[str] | None = None) -> int:
    return predictor_main(argv, build_placement, what="placement predictor", output=default_placement_dir(),
                          steps=6000)


if __name__ == "__main__":
    raise SystemExit(_main())
