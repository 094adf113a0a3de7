"""The report's figures and the data behind them, from one or more tracked runs.

Each figure is made from a small data object computed here from the SIM arrays (so a test, or a
user, can check the plotted numbers): a contact timeline per body-part pair, and penetration and
tracking error over time, one line per run (guided against unguided where both are given).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np

from remos_sim.export.simdata import PERSONS, SimScene


@dataclasses.dataclass(frozen=True)
class ContactTimeline:
    """Which body-part pairs touch in which frames.

    Attributes:
      pairs: (P,) pair labels ``part1|part2`` (as STATS.json's ``contacts.pairs``), most frequent first.
      active: (P, N) bool, the pair touches in that frame.
      force: (P, N) summed normal force of the pair's contacts per frame [N].
    """

    pairs: tuple[str, ...]
    active: np.ndarray
    force: np.ndarray


@dataclasses.dataclass(frozen=True)
class FrameSeries:
    """Per-frame measures of one run.

    Attributes:
      time: (N,) [s].
      tracking_error_mm: {person: (N,)} mean joint distance of the simulation to its target [mm].
      person_penetration_mm: (N,) deepest person-person contact per frame [mm] (0 without contact).
      ground_penetration_mm: (N,) deepest ground contact per frame [mm] (0 without contact).
    """

    time: np.ndarray
    tracking_error_mm: dict[str, np.ndarray]
    person_penetration_mm: np.ndarray
    ground_penetration_mm: np.ndarray


def contact_timeline(scene: SimScene, *, max_pairs: int = 16, include_ground: bool = True) -> ContactTimeline:
    """The contact timeline of `scene`, at most `max_pairs` pairs (the most frequent)."""
    c, N = scene.contacts, scene.num_frames
    keep = np.ones(len(c), bool) if include_ground else (c.part1 != "ground") & (c.part2 != "ground")
    labels = c.pair_labels()[keep]
    frame, force = c.frame[keep], c.force[keep].astype(np.float64)
    names, counts = np.unique(labels, return_counts=True) if len(labels) else (np.zeros(0, str), np.zeros(0))
    order = sorted(range(len(names)), key=lambda k: (-counts[k], names[k]))[:max_pairs]
    pairs = tuple(str(names[k]) for k in order)
    active, f = np.zeros((len(pairs), N), bool), np.zeros((len(pairs), N))
    for r, p in enumerate(pairs):
        sel = labels == p
        active[r, frame[sel]] = True
        np.add.at(f[r], frame[sel], force[sel])
    return ContactTimeline(pairs, active, f)


def frame_series(scene: SimScene) -> FrameSeries:
    """Tracking error and penetration per frame of `scene`."""
    N, c = scene.num_frames, scene.contacts
    err = {}
    for p in PERSONS:
        sim, tgt = scene.joints_sim(p), scene.joints_target(p)
        if sim is not None and tgt is not None:
            err[p] = np.linalg.norm(sim.astype(np.float64) - tgt, axis=-1).mean(-1) * 1000.0
    ground = (c.part1 == "ground") | (c.part2 == "ground")
    pen = {}
    for name, sel in (("person", ~ground), ("ground", ground)):
        d = np.zeros(N)
        np.maximum.at(d, c.frame[sel], np.maximum(c.depth[sel].astype(np.float64), 0.0) * 1000.0)
        pen[name] = d
    return FrameSeries(np.arange(N) / scene.fps, err, pen["person"], pen["ground"])


def plot_contact_timeline(timeline: ContactTimeline, fps: float, *, title: str = "") -> Any:
    """A figure with one row per body-part pair, bars where the pair touches, shaded by force."""
    from matplotlib.figure import Figure

    P = max(len(timeline.pairs), 1)
    fig = Figure(figsize=(9, 1.2 + 0.35 * P), layout="constrained")
    ax = fig.add_subplot()
    fmax = float(timeline.force.max(initial=0.0)) or 1.0
    for r, _ in enumerate(timeline.pairs):
        on = np.flatnonzero(timeline.active[r])
        if len(on):
            runs = np.split(on, np.flatnonzero(np.diff(on) > 1) + 1)
            bars = [(run[0] / fps, len(run) / fps) for run in runs]
            alpha = [0.35 + 0.65 * timeline.force[r, run].mean() / fmax for run in runs]
            for (x, w), a in zip(bars, alpha, strict=True):
                ax.broken_barh([(x, w)], (r - 0.4, 0.8), color="tab:orange", alpha=float(min(a, 1.0)))
    ax.set_yticks(range(len(timeline.pairs)), timeline.pairs, fontsize=8)
    ax.set_ylim(-0.6, P - 0.4)
    ax.invert_yaxis()
    ax.set_xlim(0, timeline.active.shape[1] / fps)
    ax.set_xlabel("time [s]")
    ax.set_title(title or "contacts per body-part pair (shade: normal force)")
    return fig


def plot_series(series: dict[str, FrameSeries]) -> Any:
    """Tracking error (top) and penetration (bottom) over time, one colour per run."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 5.5), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    for k, (run, s) in enumerate(series.items()):
        color = f"C{k}"
        for p, style in zip(PERSONS, ("-", "--"), strict=True):
            if p in s.tracking_error_mm:
                top.plot(s.time, s.tracking_error_mm[p], style, color=color, label=f"{run}: {p}")
        bottom.plot(s.time, s.person_penetration_mm, "-", color=color, label=f"{run}: person-person")
        bottom.plot(s.time, s.ground_penetration_mm, ":", color=color, label=f"{run}: ground")
    top.set_ylabel("tracking error [mm]")
    top.set_title("simulated humanoid against its kinematic target")
    top.legend(fontsize=8)
    bottom.set_ylabel("penetration depth [mm]")
    bottom.set_xlabel("time [s]")
    bottom.legend(fontsize=8)
    return fig


def save_figure(fig: Any, path: str | os.PathLike, *, overwrite: bool = False) -> Path:
    """Writes `fig` as PNG atomically."""
    from remos_sim.fileio import atomic_path

    with atomic_path(path, overwrite=overwrite) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    return Path(path)
