"""Training the touch predictor (:mod:`remos_sim.nn.touch`) on the planned contacts of a data set.

  python -m remos_sim.train.touch --data data/synth_v4 -o models/touch-synth --steps 1500

Trains on ``DATA/train`` (whole clips, left/right mirroring with the pairs mirrored), measures on
``DATA/val`` the per-frame precision and recall of the called-for pairs at the config's threshold and
with the +-0.15 s tolerance of the contact-fidelity metric, and writes the folder with a model card.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from remos_sim.errors import InputError
from remos_sim.fileio import write_text_atomic
from remos_sim.motion.augment import PostureJitter, jitter_posture, mirror_joints
from remos_sim.motion.clip import PairClip
from remos_sim.nn.touch import (
    TouchConfig,
    TouchNet,
    TouchPredictor,
    default_touch_dir,
    mirror_pair,
    save_touch,
    touch_features,
    touch_pairs,
    touch_targets,
)

DEFAULT_POSTURE = PostureJitter()  # the jitter the shipped predictor trains with


def _examples(clips: Sequence[PairClip], pairs: Sequence[str]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(actor joints (N, J, 3) [m], targets (N, P)) of every clip and of its mirror image."""
    mirrored = [mirror_pair(p) for p in pairs]
    perm = np.asarray([pairs.index(p) for p in mirrored])
    out = []
    for c in clips:
        if "contacts" not in c.meta:
            raise InputError("touch: a training clip has no planned 'contacts' in its meta_json")
        y = touch_targets(c.meta["contacts"], c.num_frames, pairs)
        out.append((np.asarray(c.actor, np.float64), y))
        out.append((mirror_joints(np.asarray(c.actor, np.float64), c.skeleton), y[:, perm]))
    return out


def crop_batch(data: Sequence[tuple[np.ndarray, np.ndarray]], length: int, batch: int, rng: np.random.Generator,
               features) -> tuple[torch.Tensor, torch.Tensor]:
    """A batch of `length`-frame crops of random (actor joints (N, J, 3), targets (N, ...)) examples: the
    (B, length, F) `features` of each crop's actor and the (B, length, ...) float32 targets. Each crop's
    features are computed with the frame before it (velocity and turn rate look one frame back)."""
    xb, yb = [], []
    for i in rng.integers(0, len(data), batch):
        x, y = data[i]
        s = int(rng.integers(0, x.shape[0] - length + 1))
        s0 = max(s - 1, 0)
        xb.append(features(x[s0 : s + length])[s - s0 :])
        yb.append(y[s : s + length])
    return torch.from_numpy(np.stack(xb)), torch.from_numpy(np.stack(yb).astype(np.float32))


def train_touch(clips: Sequence[PairClip], *, steps: int = 1500, batch: int = 32, lr: float = 2e-3,
                seed: int = 0, posture: PostureJitter | None = DEFAULT_POSTURE) -> tuple[TouchNet, dict]:
    """Trains a :class:`TouchNet` with binary cross-entropy on random crops of 40-80 frames, each crop's
    clip with a fresh :class:`~remos_sim.motion.augment.PostureJitter` draw (None: none)."""
    pairs = touch_pairs()
    data = _examples(clips, pairs)
    skeleton = clips[0].skeleton
    rng = np.random.default_rng(seed)

    def features(x: np.ndarray) -> np.ndarray:
        if posture is not None:
            x = jitter_posture(x, skeleton, **posture.draw(rng))
        return touch_features(x, skeleton)

    feats = np.concatenate([features(x) for x, _ in data])
    cfg = TouchConfig(pairs=pairs, num_features=feats.shape[1], fps=float(clips[0].fps))
    torch.manual_seed(seed)
    net = TouchNet(cfg)
    net.standardize_from(feats)
    ys = np.concatenate([y for _, y in data])
    pos = ys.mean(0)
    pos_weight = torch.from_numpy(np.clip((1 - pos) / np.maximum(pos, 1e-4), 1.0, 10.0).astype(np.float32))
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    t0 = time.time()
    n_min = min(x.shape[0] for x, _ in data)
    for _ in range(steps):
        L = int(rng.integers(min(40, n_min), n_min + 1))
        xb, yb = crop_batch(data, L, batch, rng, features)
        loss = torch.nn.functional.binary_cross_entropy_with_logits(net(xb), yb, pos_weight=pos_weight)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    net.eval()
    return net, {"steps": steps, "batch": batch, "lr": lr, "seed": seed, "final_loss": float(loss.detach()),
                 "seconds": time.time() - t0,
                 "posture_jitter": None if posture is None else dataclasses.asdict(posture)}


def _dilate(x: np.ndarray, r: int) -> np.ndarray:
    """(N, P) bool dilated by r frames along N."""
    out = x.copy()
    for s in range(1, r + 1):
        out[s:] |= x[:-s]
        out[:-s] |= x[s:]
    return out


def touch_scores(pred: TouchPredictor, clips: Sequence[PairClip], *, tolerance_s: float = 0.15) -> dict:
    """Per-frame recall (planned frames the prediction calls for, within `tolerance_s`) and precision
    (called-for frames within `tolerance_s` of a planned one), pooled and per family."""
    pairs = list(pred.cfg.pairs)
    by_family: dict[str, np.ndarray] = {}
    for c in clips:
        y = touch_targets(c.meta.get("contacts", []), c.num_frames, pairs) > 0.5
        p = pred.predict(c.actor, c.skeleton, c.fps) > pred.cfg.threshold
        r = int(round(tolerance_s * c.fps))
        counts = np.array([(y & _dilate(p, r)).sum(), y.sum(), (p & _dilate(y, r)).sum(), p.sum()])
        fam = str(c.meta.get("family", "?"))
        by_family[fam] = by_family.get(fam, np.zeros(4, np.int64)) + counts
    total = sum(by_family.values())

    def score(k: np.ndarray) -> dict:
        return {"recall": float(k[0] / k[1]) if k[1] else None, "planned_frames": int(k[1]),
                "precision": float(k[2] / k[3]) if k[3] else None, "called_frames": int(k[3])}

    return {"pooled": score(total), "by_family": {f: score(k) for f, k in sorted(by_family.items())},
            "tolerance_s": tolerance_s, "clips": len(clips)}


def jittered_clips(clips: Sequence[PairClip], posture: PostureJitter, *, seed: int = 0) -> list[PairClip]:
    """`clips` with each actor's posture jittered by one seeded draw per clip (a fixed robustness set)."""
    rng = np.random.default_rng(seed)
    return [c.replace(actor=jitter_posture(c.actor, c.skeleton, **posture.draw(rng))) for c in clips]


def build_touch(data_dir: str | os.PathLike, out_dir: str | os.PathLike, *, steps: int = 1500, seed: int = 0,
                max_clips: int | None = None, posture: PostureJitter | None = DEFAULT_POSTURE,
                overwrite: bool = False) -> dict:
    """Trains on ``DATA/train``, scores ``DATA/val`` as it is and with its actors' postures jittered
    (:func:`jittered_clips`, the default ranges), writes the folder and its model card."""
    from remos_sim.motion.dataset import list_split, load_pair, spread

    t0 = time.time()
    train = [load_pair(p) for p in spread(list_split(data_dir, "train"), max_clips)]
    val = [load_pair(p) for p in list_split(data_dir, "val")]
    net, stats = train_touch(train, steps=steps, seed=seed, posture=posture)
    pred = TouchPredictor(net)
    stats["val"] = touch_scores(pred, val)
    stats["val_jittered"] = touch_scores(pred, jittered_clips(val, DEFAULT_POSTURE))
    meta = {"data": Path(data_dir).name, "train_clips": len(train), "val_clips": len(val), "stats": stats,
            "seconds": time.time() - t0,
            "machine": f"{platform.machine()} {os.cpu_count()} cores, torch {torch.__version__}"}
    save_touch(out_dir, net, meta=meta, overwrite=overwrite)
    params = sum(p.numel() for p in net.parameters())
    v, vj = stats["val"], stats["val_jittered"]
    rows = [f"| {f} | {s['recall']:.3f} | {s['precision']:.3f} | {s['planned_frames']} |"
            for f, s in v["by_family"].items() if s["recall"] is not None and s["precision"] is not None]
    lines = [
        "# Touch predictor (touch-synth)", "",
        "Tells the contact-seeking guidance where an interaction calls for touch: a temporal convolution",
        f"network ({params:,} parameters, {net.cfg.layers} dilated residual blocks of {net.cfg.d} channels,",
        f"receptive field {net.receptive_field} frames) maps the actor's body motion, each frame in its own heading",
        f"frame, to per-frame probabilities of {len(net.cfg.pairs)} touch pairs (a reactor part against an actor",
        "part, one of them a hand). It sees the actor only, so the guided sample cannot talk it out of a touch.",
        "",
        f"- Data: `{meta['data']}` (`remos-sim synth`), train split ({len(train)} clips and their mirror",
        f"  images), labels = the planned contacts of each clip's meta_json; validation: {len(val)} clips.",
        f"- Training: AdamW, one-cycle LR {stats['lr']}, batch {stats['batch']}, {steps} steps, crops of 40-80",
        f"  frames, positive weight (1 - p) / p capped at 10; {stats['seconds']:.0f} s on {meta['machine']}.",
        f"- Validation (threshold {net.cfg.threshold}, +-{v['tolerance_s']} s): recall "
        f"{v['pooled']['recall']:.3f}, precision {v['pooled']['precision']:.3f} over "
        f"{v['pooled']['planned_frames']} planned pair-frames; the same clips with each actor's posture jittered "
        f"(one draw per clip of the default `PostureJitter`): recall {vj['pooled']['recall']:.3f}, precision "
        f"{vj['pooled']['precision']:.3f}.",
        "- Posture jitter in training: " + ("none" if posture is None else
                                            ", ".join(f"{k} {v}" for k, v in dataclasses.asdict(posture).items())
                                            + " (uniform, a fresh draw per crop)") + ".",
        "",
        "| family | recall | precision | planned pair-frames |",
        "|---|---|---|---|",
        *rows,
        "",
        "Families without planned contacts (shadow walking) count only toward precision.",
        "",
        "Made by:",
        "",
        "```",
        f"python -m remos_sim.train.touch --data {data_dir} -o {out_dir} --steps {steps} --seed {seed}"
        + (" --no-posture-jitter" if posture is None else ""),
        "```",
        "",
    ]
    write_text_atomic(Path(out_dir) / "MODEL_CARD.md", "\n".join(lines), overwrite=True)
    return meta


def predictor_main(argv: Sequence[str] | None, build, *, what: str, output: Path, steps: int) -> int:
    """The command line of a predictor's training module: ``build(data, out, steps=, seed=, max_clips=, posture=,
    overwrite=)`` (:func:`build_touch`, :func:`remos_sim.train.placement.build_placement`) on one thread, then
    its pooled validation scores printed."""
    import argparse

    p = argparse.ArgumentParser(description=f"train the {what} on DATA/train")
    p.add_argument("--data", required=True, help="a data set folder with train/ and val/ (remos-sim synth)")
    p.add_argument("-o", "--output", default=str(output), help="output folder (default: %(default)s)")
    p.add_argument("--steps", type=int, default=steps, help="training steps (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="seed (default: %(default)s)")
    p.add_argument("--max-clips", type=int, default=None, help="train on this many clips spread over the split")
    p.add_argument("--no-posture-jitter", action="store_true",
                   help="train on the generator's postures as they are (no PostureJitter)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing folder")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    meta = build(a.data, a.output, steps=a.steps, seed=a.seed, max_clips=a.max_clips,
                 posture=None if a.no_posture_jitter else DEFAULT_POSTURE, overwrite=a.overwrite)
    print(json.dumps(meta["stats"]["val"]["pooled"], indent=2))
    return 0


def _main(argv: Sequence[str] | None = None) -> int:
    return predictor_main(argv, build_touch, what="touch predictor", output=default_touch_dir(), steps=1500)


if __name__ == "__main__":
    raise SystemExit(_main())
