"""The import loop every data-set format shares: clips to pair files, ``dataset.json``, checks.

A format module turns a source folder into an :class:`ImportPlan`: the skeleton, the rate, and one
:class:`ClipTask` per clip with its split and a ``read()`` that returns both persons' world joints
[m], Z up. Structural problems (a missing person, a wrong column count) raise :class:`InputError`
while planning or reading; per-clip problems the format documents (e.g. ExPI's NaN sequences) raise
:class:`SkipClip` and are reported. :func:`run_import` writes the clips to ``DIR/<split>/<clip>.npz``
through a staging folder, so a failed import leaves no output behind, and ``DIR/dataset.json`` last.

On every clip it checks bone-length constancy (rigid bones of joint positions keep their length, so a
misread joint order or axis layout shows at once as a large deviation) and which axis is up (from the
feet-to-head direction).
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from remos_sim.errors import InputError, OutputExistsError
from remos_sim.fileio import write_text_atomic
from remos_sim.motion.clip import PairClip, provenance, save_pair
from remos_sim.motion.units import up_to_z
from remos_sim.skeleton import Skeleton

# A bone whose median length is below this is not checked for constancy (zero-length bones) [m].
MIN_BONE_LENGTH = 0.005
# A clip whose bones deviate more than this from their median length gets a warning (relative).
BONE_DEVIATION_WARN = 0.05


class SkipClip(Exception):
    """Raised by a clip's ``read()`` for a clip the import skips and reports (not an error)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class ClipData:
    """Both persons of one clip as read from the source.

    Attributes:
      actor_w, reactor_w: (N, J, 3) world joint positions [m], Z up, in skeleton order.
      info: what the reader found worth keeping in the clip's ``dataset.json`` record (e.g. dropped
        NaN frames); the plan's ``summarize`` turns them into notes.
    """

    actor_w: np.ndarray
    reactor_w: np.ndarray
    info: dict[str, Any] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True, kw_only=True)
class ClipTask:
    """One clip to import: its output name and split, where it comes from, and how to read it."""

    name: str
    split: str
    source: str
    read: Callable[[], ClipData]


@dataclasses.dataclass(frozen=True, kw_only=True)
class ImportPlan:
    """What a format found in a source folder, before any clip is read.

    Attributes:
      format: the format name (``remocap``, ``interhuman``, ``expi``, ``joints``).
      source: the source folder or file.
      skeleton: the skeleton of every clip.
      fps: frames per second [1/s].
      body_only: True where the source has no real finger motion.
      tasks: the clips to import.
      skipped: (source, reason) of clips left out while planning (split files, ignore lists).
      split_rule: how the splits were made, in words.
      notes: uncertain points of the format and what was found about them.
      options: the format's configuration, for the record.
    """

    format: str
    source: Path
    skeleton: Skeleton
    fps: float
    body_only: bool
    tasks: tuple[ClipTask, ...]
    skipped: tuple[tuple[str, str], ...] = ()
    split_rule: str = ""
    notes: tuple[str, ...] = ()
    options: dict[str, Any] = dataclasses.field(default_factory=dict)
    # Called once after all clips are read with their ClipData.info dicts; returns more notes.
    summarize: Callable[[list[dict[str, Any]]], list[str]] | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class ImportSummary:
    """What an import wrote.

    Attributes:
      out_dir: the data set folder.
      splits: {split: number of clips}.
      frames: total frames written (per person).
      clips: one ``dataset.json`` record per clip written.
      skipped: (source, reason) of every clip left out.
      warnings: clips whose checks look wrong (bone lengths, up axis).
      notes: the notes written to ``dataset.json``.
    """

    out_dir: Path
    splits: dict[str, int]
    frames: int
    clips: list[dict[str, Any]]
    skipped: list[tuple[str, str]]
    warnings: list[str]
    notes: list[str]

    def text(self) -> str:
        """The summary the command line prints."""
        lines = [
            f"imported {len(self.clips)} clips ({self.frames} frames) into {self.out_dir}: "
            + ", ".join(f"{k} {v}" for k, v in self.splits.items())
        ]
        if self.clips:
            worst = max(self.clips, key=lambda c: c["bone_dev_max"])
            lines.append(
                f"bone lengths: max relative deviation {100 * worst['bone_dev_max']:.2f}% "
                f"({worst['name']}, bone {worst['bone_dev_bone']})"
            )
        if self.skipped:
            lines.append(f"skipped {len(self.skipped)}:")
            lines += [f"  {s}: {r}" for s, r in self.skipped]
        if self.warnings:
            lines.append(f"warnings {len(self.warnings)}:")
            lines += [f"  {w}" for w in self.warnings]
        if self.notes:
            lines.append("notes:")
            lines += [f"  {n}" for n in self.notes]
        return "\n".join(lines)


# Conversions (remos_sim.motion.units: the same units and the same Y-up rotation as `convert`) --------


def to_z_up(x: np.ndarray, up: str) -> np.ndarray:
    """(..., 3) positions with `up` ('y' or 'z') as the up axis to Z up: Y up is turned by +90 degrees
    about X, (x, y, z) -> (x, -z, y), right-handed kept."""
    return up_to_z(x, up)


FLOOR_CHOICES = ("none", "shared", "each")


def place_on_floor(actor_w: np.ndarray, reactor_w: np.ndarray, skeleton: Skeleton, floor: str):
    """Shifts the pair vertically: ``none`` keeps the source's heights; ``shared`` moves both persons by
    one offset so that the lowest ankle or toe joint over the clip is at z = 0 (relative heights kept,
    as lifts need); ``each`` does so for each person separately. Returns (actor, reactor, offsets [m])."""
    if floor not in FLOOR_CHOICES:
        raise InputError(f"floor must be one of {', '.join(FLOOR_CHOICES)}, got {floor!r}")
    feet = list(skeleton.ankles + skeleton.toes)
    lo = [float(x[:, feet, 2].min()) for x in (actor_w, reactor_w)]
    if floor == "none":
        return actor_w, reactor_w, (0.0, 0.0)
    off = (min(lo), min(lo)) if floor == "shared" else tuple(lo)
    shift = lambda x, o: x - np.asarray([0.0, 0.0, o], dtype=x.dtype)  # noqa: E731
    return shift(actor_w, off[0]), shift(reactor_w, off[1]), (-off[0], -off[1])


# Checks ------------------------------------------------------------------------------------------


def bone_deviation(skeleton: Skeleton, x: np.ndarray) -> tuple[float, int]:
    """Largest relative deviation of a bone's length from its median over the clip, and that bone.

    Args:
      x: (N, J, 3) joint positions [m].
    Returns:
      (max over bones and frames of |L - median(L)| / median(L), index into ``skeleton.bones``);
      bones shorter than MIN_BONE_LENGTH are left out; (0.0, -1) where none is left.
    """
    L = skeleton.bone_lengths(np.asarray(x, dtype=np.float64))  # (N, B) [m]
    med = np.median(L, axis=0)
    ok = med >= MIN_BONE_LENGTH
    if not ok.any():
        return 0.0, -1
    dev = np.abs(L[:, ok] - med[ok]).max(axis=0) / med[ok]
    b = int(np.argmax(dev))
    return float(dev[b]), int(np.flatnonzero(ok)[b])


def head_index(skeleton: Skeleton) -> int | None:
    """The joint used as the top of the body for the up check: a head joint, else None."""
    names = [n.lower() for n in skeleton.joint_names]
    for want in ("head", "fhead", "headend"):
        if want in names:
            return names.index(want)
    cands = [j for j, n in enumerate(names) if "head" in n]
    return cands[0] if cands else None


def up_check(skeleton: Skeleton, x: np.ndarray) -> dict[str, Any] | None:
    """Which world axis points from the feet to the head, over a clip of (N, J, 3) positions.

    Returns {"axis": e.g. "+z", "head_above_feet": share of frames with the head higher in z than the
    mean of the ankles}, or None where the skeleton has no head joint.
    """
    h = head_index(skeleton)
    if h is None:
        return None
    v = x[:, h] - x[:, list(skeleton.ankles)].mean(axis=1)  # (N, 3)
    m = v.mean(axis=0)
    a = int(np.argmax(np.abs(m)))
    return {"axis": ("+" if m[a] >= 0 else "-") + "xyz"[a], "head_above_feet": float((v[:, 2] > 0).mean())}


def check_finite(where: str, x: np.ndarray) -> None:
    bad = ~np.isfinite(x)
    if bad.any():
        n = int(np.flatnonzero(bad.reshape(len(x), -1).any(axis=1))[0])
        raise InputError(f"{where}: NaN or infinite values (first in frame {n}); this format has none")


# The loop ----------------------------------------------------------------------------------------


def _bone_name(skeleton: Skeleton, b: int) -> str:
    if b < 0:
        return "-"
    p, c = skeleton.bones[b]
    return f"{skeleton.joint_names[p]}-{skeleton.joint_names[c]}"


def _check_out_dir(out_dir: Path, tasks: Iterable[ClipTask], overwrite: bool) -> list[Path]:
    """Raises OutputExistsError before anything is read if an output exists and may not be replaced.

    Returns the clip files of a previous import (its ``dataset.json``) that this one does not write;
    they are removed on success with `overwrite`, so the folder describes one import only.
    """
    targets = {out_dir / t.split / f"{t.name}.npz" for t in tasks}
    existing = [p for p in sorted(targets) if p.exists()]
    meta = out_dir / "dataset.json"
    if meta.exists():
        existing.insert(0, meta)
    if existing and not overwrite:
        more = f" and {len(existing) - 1} more" if len(existing) > 1 else ""
        raise OutputExistsError(f"{existing[0]}{more} already exist (pass --overwrite to replace them)")
    stale = []
    if meta.exists():
        try:
            old = json.loads(meta.read_text())
            for c in old.get("clips", []):
                p = out_dir / str(c.get("file", ""))
                if p.suffix == ".npz" and p.is_file() and p not in targets and out_dir in p.parents:
                    stale.append(p)
        except (json.JSONDecodeError, AttributeError, TypeError):
            pass  # an unreadable old dataset.json is replaced; its clips are left alone
    return stale


def run_import(
    plan: ImportPlan,
    out_dir: str | os.PathLike,
    *,
    overwrite: bool = False,
    progress: Callable[[Iterable[ClipTask], int], Iterator[ClipTask]] | None = None,
    record: dict[str, Any] | None = None,
    floor: str = "none",
) -> ImportSummary:
    """Reads every clip of `plan`, checks it and writes the data set folder.

    Args:
      out_dir: the data set folder; ``<split>/<clip>.npz`` and ``dataset.json`` are written in it.
      overwrite: replace existing outputs (and the clips a previous import listed).
      progress: wraps the task iterable (``progress(tasks, total)``), e.g. with a progress bar.
      record: extra fields for each clip's provenance record (e.g. the command-line arguments).
      floor: ``none`` (the source's heights), ``shared`` or ``each`` (see :func:`place_on_floor`).
    Raises:
      InputError: for a structural problem in the source; nothing is written then.
      OutputExistsError: if an output exists and `overwrite` is false.
    """
    out_dir = Path(out_dir)
    names = [(t.split, t.name) for t in plan.tasks]
    dup = sorted({f"{s}/{n}" for s, n in names if names.count((s, n)) > 1})
    if dup:
        raise InputError(f"{plan.source}: two clips would be written as {dup[0]}.npz")
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{out_dir}: exists and is not a folder")
    stale = _check_out_dir(out_dir, plan.tasks, overwrite)
    if not plan.tasks:
        why = "; ".join(f"{s}: {r}" for s, r in plan.skipped[:3])
        raise InputError(f"{plan.source}: no clip to import" + (f" (skipped: {why})" if why else ""))

    out_dir.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".import-", dir=out_dir))
    skel = plan.skeleton
    clips: list[dict[str, Any]] = []
    infos: list[dict[str, Any]] = []
    skipped = list(plan.skipped)
    warnings: list[str] = []
    try:
        tasks: Iterable[ClipTask] = plan.tasks
        if progress is not None:
            tasks = progress(plan.tasks, len(plan.tasks))
        for t in tasks:
            try:
                data = t.read()
            except SkipClip as e:
                skipped.append((t.source, str(e)))
                continue
            a, r = np.asarray(data.actor_w), np.asarray(data.reactor_w)
            if a.shape != r.shape:
                raise InputError(f"{t.source}: actor and reactor differ in shape: {a.shape} and {r.shape}")
            check_finite(t.source, a)
            check_finite(t.source, r)
            a, r, lift = place_on_floor(a, r, skel, floor)
            dev_a, bone_a = bone_deviation(skel, a)
            dev_r, bone_r = bone_deviation(skel, r)
            dev, bone, who = (dev_a, bone_a, "actor") if dev_a >= dev_r else (dev_r, bone_r, "reactor")
            up = up_check(skel, np.concatenate([a, r]))
            rec: dict[str, Any] = {
                "name": t.name,
                "split": t.split,
                "file": f"{t.split}/{t.name}.npz",
                "source": t.source,
                "frames": int(a.shape[0]),
                "bone_dev_max": round(dev, 6),
                "bone_dev_bone": _bone_name(skel, bone),
                "bone_dev_person": who,
                "foot_z_min": round(float(min(a[:, list(skel.ankles + skel.toes), 2].min(),
                                              r[:, list(skel.ankles + skel.toes), 2].min())), 4),
            }
            if up is not None:
                rec["up_axis"] = up["axis"]
                rec["head_above_feet"] = round(up["head_above_feet"], 4)
                if up["axis"] != "+z":
                    warnings.append(f"{t.name}: the feet-to-head direction is {up['axis']}, not +z")
            if dev > BONE_DEVIATION_WARN:
                warnings.append(
                    f"{t.name}: bone {rec['bone_dev_bone']} of the {who} varies by {100 * dev:.1f}% "
                    f"(over {100 * BONE_DEVIATION_WARN:.0f}%: check the joint order and layout)"
                )
            rec["height_max"] = round(float(max(np.ptp(x[:, :, 2], axis=1).max() for x in (a, r))), 4)
            if floor != "none":
                rec["floor_shift"] = [round(v, 5) for v in lift]
            rec.update(data.info)
            clip = PairClip(actor=a, reactor=r, skeleton=skel, fps=plan.fps, body_only=plan.body_only)
            clip = clip.with_record(
                "import", format=plan.format, source=t.source, dataset=str(plan.source), **(record or {})
            )
            save_pair(clip, staging / t.split / f"{t.name}.npz")
            clips.append(rec)
            infos.append(data.info)
        if not clips:
            why = "; ".join(f"{s}: {r}" for s, r in skipped[:3])
            raise InputError(f"{plan.source}: every clip was skipped ({why})")
        notes = list(plan.notes) + (plan.summarize(infos) if plan.summarize else [])
        notes += _aggregate_notes(clips)
        splits: dict[str, int] = {}
        for c in clips:
            splits[c["split"]] = splits.get(c["split"], 0) + 1
        for c in clips:
            dst = out_dir / c["file"]
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(staging / c["file"], dst)
        for p in stale:
            p.unlink(missing_ok=True)
        frames = sum(c["frames"] for c in clips)
        doc = {
            "source": {"format": plan.format, "path": str(plan.source), "options": plan.options},
            "skeleton": skel.name,
            "joint_names": list(skel.joint_names),
            "parents": list(skel.parents),
            "num_joints": skel.num_joints,
            "body_joints": len(skel.body_indices),
            "hand_joints": len(skel.hand_indices),
            "fps": plan.fps,
            "body_only": plan.body_only,
            "units": "m",
            "up": "z",
            "floor": floor,
            "splits": splits,
            "split_rule": plan.split_rule,
            "frames": frames,
            "clips": clips,
            "skipped": [{"source": s, "reason": r} for s, r in skipped],
            "warnings": warnings,
            "notes": notes,
            "provenance": provenance("import", format=plan.format, **(record or {})),
        }
        write_text_atomic(out_dir / "dataset.json", json.dumps(doc, indent=1) + "\n", overwrite=True)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return ImportSummary(out_dir=out_dir, splits=splits, frames=frames, clips=clips, skipped=skipped,
                         warnings=warnings, notes=notes)  # fmt: skip


def _aggregate_notes(clips: list[dict[str, Any]]) -> list[str]:
    """Notes on the checks every format gets: bone-length constancy and the up axis."""
    devs = np.asarray([c["bone_dev_max"] for c in clips])
    heights = np.asarray([c["height_max"] for c in clips])
    out = [
        f"body extent along z (a units check): median over clips {np.median(heights):.2f} m, "
        f"range {heights.min():.2f}-{heights.max():.2f} m",
        f"bone-length constancy: median over clips of the max relative deviation {100 * np.median(devs):.2f}%, "
        f"worst {100 * devs.max():.2f}%; {int((devs > BONE_DEVIATION_WARN).sum())} of {len(clips)} clips "
        f"over {100 * BONE_DEVIATION_WARN:.0f}%"
    ]
    axes = [c["up_axis"] for c in clips if "up_axis" in c]
    if axes:
        share = np.mean([c["head_above_feet"] for c in clips if "up_axis" in c])
        found = {a: axes.count(a) for a in sorted(set(axes))}
        out.append(
            f"up axis after conversion (feet-to-head direction): {found} clips; "
            f"head above the ankles in {100 * share:.1f}% of frames"
        )
    return out


def rel(path: Path, root: Path) -> str:
    """A relative source path for messages and records."""
    try:
        return str(path.relative_to(root))
    except ValueError:
        return str(path)


def require_dir(path: Path, what: str) -> Path:
    if not path.is_dir():
        raise InputError(f"{path}: no such folder (expected {what})")
    return path


def check_same_length(where: str, a: np.ndarray, b: np.ndarray, names: tuple[str, str]) -> None:
    if len(a) != len(b):
        raise InputError(
            f"{where}: {names[0]} has {len(a)} frames and {names[1]} has {len(b)}; "
            "the two persons of a clip must have the same number of frames"
        )
