"""Data sets of pair files: folders, splits by clip, and windows of N frames.

A data set folder holds one folder of pair files per split (``DIR/train/*.npz``, ``DIR/val``,
``DIR/test``; ``DIR/all`` where the source has no split) and a ``dataset.json`` describing it.
The synthetic generator and every importer write this layout; training and evaluation read it.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TypeVar

import numpy as np

from remos_sim.errors import InputError
from remos_sim.motion.clip import PairClip, load_pair

T = TypeVar("T")


def spread(items: Sequence[T], n: int | None) -> list[T]:
    """`n` of `items` evenly spaced over the sequence, in order (all where `n` is None or >= len).

    A split sorted by name groups clips by family; its first n would all be one family, n spread over
    it sample every part.
    """
    items = list(items)
    if n is None or n >= len(items):
        return items
    idx = np.unique(np.round(np.linspace(0, len(items) - 1, max(1, n))).astype(np.int64))
    return [items[i] for i in idx]


def list_split(data_dir: str | os.PathLike, split: str) -> list[Path]:
    """The pair files of one split, sorted by name.

    A folder of pair files with no split folders serves as every split (a clear choice for
    evaluating a plain folder); otherwise ``DIR/<split>/`` must exist.
    """
    root = Path(data_dir)
    if not root.is_dir():
        raise InputError(f"{root}: no such data folder")
    folder = root / split
    if folder.is_dir():
        files = sorted(folder.glob("*.npz"))
    else:
        subdirs = sorted(p.name for p in root.iterdir() if p.is_dir() and any(p.glob("*.npz")))
        if subdirs:
            raise InputError(f"{root}: no split {split!r}; it has {subdirs} (to split a folder by clip, import it "
                             f"with --split 80/10/10, e.g. remos-sim import joints SRC -o DIR --split 80/10/10)")
        files = sorted(root.glob("*.npz"))
    if not files:
        raise InputError(f"{folder if folder.is_dir() else root}: no .npz pair files")
    return files


def load_split(data_dir: str | os.PathLike, split: str) -> list[PairClip]:
    """The clips of one split (see :func:`list_split`); all must share one skeleton."""
    clips = [load_pair(p) for p in list_split(data_dir, split)]
    names = {c.skeleton.name for c in clips}
    if len(names) > 1:
        raise InputError(f"{data_dir}/{split}: clips have different skeletons {sorted(names)}")
    return clips


def dataset_info(data_dir: str | os.PathLike) -> dict:
    """The folder's ``dataset.json``, or an empty dict where there is none."""
    p = Path(data_dir) / "dataset.json"
    if not p.is_file():
        return {}
    try:
        return json.loads(p.read_text())
    except json.JSONDecodeError as e:
        raise InputError(f"{p}: not valid JSON ({e})") from None


def split_by_clip(names: Sequence[str], fractions: Sequence[float], seed: int = 0) -> list[list[str]]:
    """Clip names shuffled with `seed` and cut into groups of the given fractions (whole clips)."""
    if any(f < 0 for f in fractions) or not np.isclose(sum(fractions), 1.0):
        raise InputError(f"split fractions must be non-negative and sum to 1, got {list(fractions)}")
    order = np.random.default_rng(seed).permutation(len(names))
    cuts = np.round(np.cumsum(fractions)[:-1] * len(names)).astype(int)
    return [[names[i] for i in part] for part in np.split(order, cuts)]


def window_starts(num_frames: int, window: int, stride: int) -> np.ndarray:
    """Start frames of the windows of `window` frames every `stride` frames (the last one flush)."""
    if window < 1 or stride < 1:
        raise InputError(f"window and stride must be >= 1, got {window} and {stride}")
    if num_frames < window:
        return np.zeros(0, dtype=np.int64)
    starts = np.arange(0, num_frames - window + 1, stride)
    if starts[-1] != num_frames - window:
        starts = np.append(starts, num_frames - window)
    return starts.astype(np.int64)


def make_windows(clips: Sequence[PairClip], window: int, stride: int) -> dict[str, np.ndarray]:
    """Windows of all clips with a reactor.

    Returns:
      ``actor``, ``reactor``: (M, window, J, 3) float32 world joints [m];
      ``clip``, ``start``: (M,) the clip index and start frame of each window.
    """
    actor, reactor, clip_idx, start = [], [], [], []
    for i, c in enumerate(clips):
        if c.reactor is None:
            raise InputError(f"clip {i} has no reactor; training and evaluation need pairs")
        for s in window_starts(c.num_frames, window, stride):
            actor.append(c.actor[s : s + window])
            reactor.append(c.reactor[s : s + window])
            clip_idx.append(i)
            start.append(s)
    if not actor:
        raise InputError(f"no clip has the {window} frames a window needs")
    return {
        "actor": np.stack(actor),
        "reactor": np.stack(reactor),
        "clip": np.asarray(clip_idx, dtype=np.int64),
        "start": np.asarray(start, dtype=np.int64),
    }
