"""The motion feature extractor behind FID, Diversity and Multimodality (Sec. 5.3).

A small temporal convolution network classifies the interaction family of a reactor window (the
synthetic data set stores a ``family`` label in each clip's ``meta_json``), like the
action-recognition features of the motion-synthesis literature; its penultimate layer is the
embedding. Two extractors are trained on the training split, one on the reactor's body joints in the
normalized frame of Sec. 5.1 (relative to the actor's root, so where the reactor stands counts) and
one on its finger joints relative to their wrists. They are shipped in ``models/features-synth/``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch import nn

from remos_sim.errors import CheckpointError, InputError
from remos_sim.fileio import atomic_path, write_text_atomic
from remos_sim.motion.clip import PairClip
from remos_sim.motion.normalize import normalize
from remos_sim.skeleton import Skeleton, resolve_skeleton

PARTS = ("body", "hands")


@dataclasses.dataclass(frozen=True, kw_only=True)
class FeatureConfig:
    """One extractor.

    Attributes:
      part: ``body`` or ``hands``: which reactor joints it reads.
      num_joints: K joints of that part.
      classes: family names, in label order.
      window: frames of each training window (the network itself takes any length >= 4).
      hidden, embed: channel widths of the convolutions and of the embedding.
    """

    part: str
    num_joints: int
    classes: tuple[str, ...]
    window: int = 40
    hidden: int = 64
    embed: int = 32

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["classes"] = list(self.classes)
        return d


class FeatureNet(nn.Module):
    """(B, N, K, 3) standardized joints -> (B, embed) embedding; `logits` classifies the family."""

    def __init__(self, cfg: FeatureConfig) -> None:
        super().__init__()
        self.cfg = cfg
        c_in, h = cfg.num_joints * 3, cfg.hidden
        self.conv = nn.Sequential(
            nn.Conv1d(c_in, h, 5, padding=2), nn.SiLU(),
            nn.Conv1d(h, h, 5, padding=2, stride=2), nn.SiLU(),
            nn.Conv1d(h, h, 3, padding=1), nn.SiLU(),
        )  # fmt: skip
        self.embed = nn.Linear(h, cfg.embed)
        self.head = nn.Linear(cfg.embed, len(cfg.classes))
        self.register_buffer("mean", torch.zeros(cfg.num_joints, 3))
        self.register_buffer("std", torch.ones(cfg.num_joints, 3))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, N, K, 3) joints [m] of the part -> (B, embed)."""
        z = (x - self.mean) / self.std
        h = self.conv(z.flatten(-2).transpose(1, 2))  # (B, hidden, N')
        return torch.tanh(self.embed(h.mean(-1)))

    def logits(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.forward(x))


def part_joints(reactor_n: np.ndarray, skeleton: Skeleton, part: str) -> np.ndarray:
    """(..., N, K, 3) the body or finger joints of normalized (..., N, J, 3) joints."""
    idx = skeleton.body_indices if part == "body" else skeleton.hand_indices
    return reactor_n[..., idx, :]


def reactor_features_input(actor_w: np.ndarray, reactor_w: np.ndarray, skeleton: Skeleton, part: str) -> np.ndarray:
    """The extractor's input: (..., N, K, 3) reactor joints of `part` in the normalized frame [m]."""
    return part_joints(np.asarray(normalize(actor_w, reactor_w, skeleton).reactor), skeleton, part)


@dataclasses.dataclass(frozen=True)
class FeatureExtractor:
    """The shipped pair of extractors and the skeleton they read."""

    skeleton: Skeleton
    nets: dict  # part -> FeatureNet

    def embed(self, actor_w: np.ndarray, reactor_w: np.ndarray, part: str, *, window: int = 40,
              stride: int = 20) -> np.ndarray:
        """(M, D) embeddings of the windows of one clip (N, J, 3) or of a batch (B, N, J, 3).

        Windows of `window` frames every `stride` frames (the whole clip if shorter).
        """
        if part not in self.nets:
            raise InputError(f"no {part!r} feature extractor; have {sorted(self.nets)}")
        a = np.asarray(actor_w, np.float32)
        r = np.asarray(reactor_w, np.float32)
        if a.ndim == 3:
            a, r = a[None], r[None]
        x = reactor_features_input(a, r, self.skeleton, part)  # (B, N, K, 3)
        n = x.shape[1]
        w = min(window, n)
        starts = list(range(0, n - w + 1, stride))
        if starts[-1] != n - w:
            starts.append(n - w)
        xs = np.concatenate([x[:, s : s + w] for s in starts])
        with torch.no_grad():
            return self.nets[part](torch.from_numpy(np.ascontiguousarray(xs))).numpy().astype(np.float64)


def clip_family(clip: PairClip) -> str | None:
    """The interaction family a clip's ``meta`` names (its own ``family``, else the last stage record's), or None."""
    f = clip.meta.get("family")
    if f is None:
        for rec in clip.meta.get("history", []):
            f = rec.get("family", f)
    return None if f is None else str(f)


def family_labels(clips: Sequence[PairClip]) -> tuple[np.ndarray, tuple[str, ...]]:
    """(C,) integer labels from each clip's family (:func:`clip_family`) and the sorted family names."""
    fams = [clip_family(c) for c in clips]
    for i, f in enumerate(fams):
        if f is None:
            raise InputError(f"clip {i} has no 'family' in its meta_json; the feature extractor needs labels")
    classes = tuple(sorted(set(fams)))
    return np.asarray([classes.index(f) for f in fams], dtype=np.int64), classes


def train_extractor(clips: Sequence[PairClip], part: str, *, steps: int = 600, batch: int = 64, window: int = 40,
                    seed: int = 0, lr: float = 2e-3) -> tuple[FeatureNet, dict]:
    """Trains one extractor on the clips (random windows, left/right mirroring); returns it and its stats."""
    from remos_sim.motion.augment import mirror_joints

    labels, classes = family_labels(clips)
    skel = clips[0].skeleton
    xs = [reactor_features_input(c.actor, c.reactor, skel, part) for c in clips]
    xs_m = [reactor_features_input(mirror_joints(c.actor, skel), mirror_joints(c.reactor, skel), skel, part)
            for c in clips]
    cat = np.concatenate(xs).reshape(-1, xs[0].shape[1], 3)
    cfg = FeatureConfig(part=part, num_joints=xs[0].shape[1], classes=classes, window=window)
    torch.manual_seed(seed)
    net = FeatureNet(cfg)
    net.mean.copy_(torch.from_numpy(cat.mean(0)))
    net.std.copy_(torch.from_numpy(np.maximum(cat.std(0), 1e-3)))
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    rng = np.random.default_rng(seed)
    t0 = time.time()
    for _ in range(steps):
        ci = rng.integers(0, len(clips), batch)
        batch_x = []
        for c in ci:
            src = xs_m[c] if rng.random() < 0.5 else xs[c]
            s = rng.integers(0, max(1, src.shape[0] - window + 1))
            batch_x.append(src[s : s + window])
        x = torch.from_numpy(np.stack(batch_x))
        loss = nn.functional.cross_entropy(net.logits(x), torch.from_numpy(labels[ci]))
        opt.zero_grad()
        loss.backward()
        opt.step()
    net.eval()
    return net, {"steps": steps, "batch": batch, "final_loss": float(loss.detach()), "seconds": time.time() - t0}


def accuracy(net: FeatureNet, clips: Sequence[PairClip], classes: Sequence[str]) -> float:
    """Family classification accuracy over the windows of `clips` whose family is among `classes`
    (clips of other families, e.g. ones added to the generator after the extractor was trained, are
    left out; 0 where none is left)."""
    skel = clips[0].skeleton
    hits, total = 0, 0
    for c in clips:
        fam = clip_family(c)
        if fam not in classes:
            continue
        lab = list(classes).index(fam)
        x = reactor_features_input(c.actor, c.reactor, skel, net.cfg.part)
        w = min(net.cfg.window, x.shape[0])
        xs = np.stack([x[s : s + w] for s in range(0, x.shape[0] - w + 1, max(1, w // 2))])
        with torch.no_grad():
            pred = net.logits(torch.from_numpy(xs)).argmax(-1).numpy()
        hits += int((pred == lab).sum())
        total += len(pred)
    return hits / max(total, 1)


def save_extractor(directory: str | os.PathLike, skeleton: Skeleton, nets: dict, *, meta: dict,
                   overwrite: bool = False) -> Path:
    """Writes ``<part>.safetensors`` and ``config.json`` into `directory` atomically."""
    from safetensors.torch import save_file

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    for part, net in nets.items():
        with atomic_path(d / f"{part}.safetensors", overwrite=overwrite) as tmp:
            save_file({k: v.contiguous() for k, v in net.state_dict().items()}, str(tmp))
    cfg = {
        "skeleton": skeleton.name, "joint_names": list(skeleton.joint_names), "parents": list(skeleton.parents),
        "parts": {p: n.cfg.to_dict() for p, n in nets.items()}, "meta": meta,
    }  # fmt: skip
    write_text_atomic(d / "config.json", json.dumps(cfg, indent=2), overwrite=overwrite)
    return d


def load_extractor(directory: str | os.PathLike) -> FeatureExtractor:
    """Reads an extractor folder written by :func:`save_extractor`.

    Raises:
      CheckpointError: where the folder, its config or its weights are missing or corrupt.
    """
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    d = Path(directory)
    try:
        cfg = json.loads((d / "config.json").read_text())
        skel = resolve_skeleton(cfg["skeleton"], cfg["joint_names"], cfg["parents"])
        nets = {}
        for part, pc in cfg["parts"].items():
            net = FeatureNet(FeatureConfig(**{**pc, "classes": tuple(pc["classes"])}))
            net.load_state_dict(load_file(str(d / f"{part}.safetensors")))
            nets[part] = net.eval()
    except FileNotFoundError as e:
        raise CheckpointError(f"{d}: feature extractor file missing ({e.filename})") from None
    except (json.JSONDecodeError, KeyError, TypeError, RuntimeError, SafetensorError) as e:
        raise CheckpointError(f"{d}: corrupt feature extractor ({type(e).__name__}: {e})") from None
    return FeatureExtractor(skeleton=skel, nets=nets)


def default_extractor_dir() -> Path:
    """The shipped ``models/features-synth`` (package data of an installed wheel, or the repository's)."""
    from remos_sim.resources import shipped_path

    return shipped_path("models", "features-synth")


def build_extractor(data_dir: str | os.PathLike, out_dir: str | os.PathLike, *, steps: int = 600, seed: int = 0,
                    overwrite: bool = False) -> dict:
    """Trains the body (and, with fingers, the hands) extractor on ``DATA/train``, measures the family
    accuracy on ``DATA/val``, and writes the folder with a model card. Returns the card's numbers."""
    import platform

    from remos_sim.motion.dataset import load_split

    t0 = time.time()
    train_clips = load_split(data_dir, "train")
    val_clips = load_split(data_dir, "val")
    skel = train_clips[0].skeleton
    parts = ["body"] + (["hands"] if skel.has_hands and not all(c.body_only for c in train_clips) else [])
    nets, stats = {}, {}
    for part in parts:
        net, st = train_extractor(train_clips, part, steps=steps, seed=seed)
        st["val_accuracy"] = accuracy(net, val_clips, net.cfg.classes)
        st["train_accuracy"] = accuracy(net, train_clips[::8], net.cfg.classes)
        nets[part], stats[part] = net, st
    meta = {"data": str(Path(data_dir).resolve()), "stats": stats, "seconds": time.time() - t0,
            "machine": f"{platform.machine()} {os.cpu_count()} cores, torch {torch.__version__}"}
    save_extractor(out_dir, skel, nets, meta=meta, overwrite=overwrite)
    lines = [
        "# Motion feature extractor (features-synth)", "",
        "Embeddings for FID, Diversity and Multimodality of `remos-sim eval` (Sec. 5.3). A temporal",
        "convolution network per part classifies the interaction family of a reactor window; the",
        f"{nets['body'].cfg.embed}-d tanh layer before the classifier is the embedding.", "",
        f"- Data: `{meta['data']}`, train split ({len(train_clips)} clips), families "
        f"{', '.join(nets['body'].cfg.classes)}.",
        "- Input: the reactor's joints of the part in the normalized frame of Sec. 5.1 (body: relative to "
        "the actor's root; hands: fingers relative to their wrist), standardized; windows of "
        f"{nets['body'].cfg.window} frames, random crops, left/right mirroring.",
        f"- Training: Adam 2e-3, batch 64, {steps} steps per part, seed {seed}; "
        f"{meta['seconds']:.0f} s on {meta['machine']}.",
        "",
        "| part | val accuracy | train accuracy | final loss |",
        "|---|---|---|---|",
        *[f"| {p} | {s['val_accuracy']:.3f} | {s['train_accuracy']:.3f} | {s['final_loss']:.3f} |"
          for p, s in stats.items()],
        "",
        "Made by:",
        "",
        "```",
        f"python -m remos_sim.eval.features --data {data_dir} -o {out_dir} --steps {steps} --seed {seed}",
        "```",
        "",
    ]
    write_text_atomic(Path(out_dir) / "MODEL_CARD.md", "\n".join(lines), overwrite=True)
    return meta


def _main(argv: Sequence[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(description="train the FID feature extractor on DATA/train")
    p.add_argument("--data", required=True)
    p.add_argument("-o", "--output", default=str(default_extractor_dir()))
    p.add_argument("--steps", type=int, default=600)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--overwrite", action="store_true")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    meta = build_extractor(a.data, a.output, steps=a.steps, seed=a.seed, overwrite=a.overwrite)
    print(json.dumps(meta["stats"], indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
