"""Stick-figure contact sheet of generated clips: a few frames of each family in one PNG."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from remos_sim.fileio import atomic_path
from remos_sim.motion.clip import PairClip
from remos_sim.synth.checks import contact_distance

_COLORS = {"actor": "#c0392b", "reactor": "#2471a3"}


def draw_preview(
    clips: Sequence[PairClip], path: str | os.PathLike, *, frames_per_clip: int = 5, overwrite: bool = False
) -> Path:
    """Writes a PNG with one row per clip (its family as title) and `frames_per_clip` evenly spaced
    frames per row, actor red, reactor blue; hands in a planned contact are ringed in green."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows, cols = len(clips), frames_per_clip
    fig = plt.figure(figsize=(2.6 * cols, 2.8 * rows), dpi=80)
    for r, clip in enumerate(clips):
        bones = clip.skeleton.bones
        both = np.concatenate([clip.actor, clip.reactor], axis=1)  # (N, 2J, 3)
        span = (both.max(1) - both.min(1))[:, :2].max()
        half = 0.5 * max(span, float(both[..., 2].max())) + 0.1
        # Look across the line between the two persons, framing each frame on the pair.
        d = (clip.reactor[:, 0] - clip.actor[:, 0]).mean(0)
        azim = float(np.degrees(np.arctan2(d[1], d[0]))) - 90.0
        contacts = clip.meta.get("contacts", [])
        for k, f in enumerate(np.linspace(0, clip.num_frames - 1, cols).round().astype(int)):
            ax = fig.add_subplot(rows, cols, r * cols + k + 1, projection="3d")
            for who, x in (("actor", clip.actor[f]), ("reactor", clip.reactor[f])):
                for a, b in bones:
                    ax.plot(*zip(x[a], x[b], strict=True), color=_COLORS[who], lw=1.2)
            for ct in contacts:
                if ct["start"] <= f < ct["end"]:
                    who, hand = ct["hand"].split(":")
                    x = clip.actor if who == "actor" else clip.reactor
                    w = x[f, clip.skeleton.index(hand.replace("_hand", "_wrist"))]
                    d = contact_distance(clip.actor[f : f + 1], clip.reactor[f : f + 1], ct)[0]
                    ax.scatter(*w, s=60, facecolors="none", edgecolors="green" if d < 0.02 else "orange")
            c = 0.5 * (both[f].min(0) + both[f].max(0))
            ax.set_xlim(c[0] - half, c[0] + half)
            ax.set_ylim(c[1] - half, c[1] + half)
            ax.set_zlim(0, 2 * half)
            ax.set_box_aspect((1, 1, 1))
            ax.view_init(elev=12, azim=azim)
            ax.set_xticks([]), ax.set_yticks([]), ax.set_zticks([])
            ax.set_title(f"{clip.meta.get('family', '')} f{f}" if k == 0 else f"f{f}", fontsize=8)
    fig.tight_layout()
    with atomic_path(path, overwrite=overwrite) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return Path(path)
