"""BVH files: parse, write, and forward kinematics in the file's own units and axes.

A BVH file is a hierarchy (joints with an OFFSET from their parent, CHANNELS, End Sites) followed by
frames of channel values. This module reads any channel layout: any rotation order, fewer than three
rotation axes, position channels on any joint (not only the root), End Sites. Nothing here converts
units or axes; :mod:`remos_sim.motion.units` and :mod:`remos_sim.motion.convert` do that.

Conventions (those of the common BVH readers):
  - Rotation channels are intrinsic rotations applied in channel order, in degrees:
    ``CHANNELS 3 Zrotation Yrotation Xrotation`` means ``R = Rz(a) @ Ry(b) @ Rx(c)``.
  - A joint's local transform is ``p_w[j] = p_w[parent] + R_w[parent] @ t[j]`` and
    ``R_w[j] = R_w[parent] @ R_local[j]``, where the local translation ``t[j]`` is the OFFSET, with
    each axis that has a position channel replaced by that channel's value (the root's position
    channels are its translation in the file's world frame).
  - Channel values of a :class:`BvhMotion` are stored joint after joint in joint order; the columns
    of joint ``j`` are ``hierarchy.channel_slice(j)``, in the order of ``hierarchy.channels[j]``.
  - Quaternions are (w, x, y, z), as everywhere in remos_sim.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import warnings
from collections.abc import Sequence
from functools import cached_property
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from remos_sim.errors import InputError
from remos_sim.fileio import atomic_path

ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
_CHANNEL_CANON = {c.lower(): c for c in ROTATION_CHANNELS + POSITION_CHANNELS}


# Data classes ------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class BvhHierarchy:
    """The skeleton part of a BVH file, in file units.

    Attributes:
      names: (J,) unique joint names; joint 0 is the root.
      parents: (J,) parent index of each joint, -1 for the root; ``parents[j] < j``.
      offsets: (J, 3) float64 OFFSET of each joint from its parent [file units, file axes].
      channels: (J,) per joint, its channel names in file order, e.g.
        ``("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")``.
      end_site_parents: (E,) the joint each End Site hangs from.
      end_site_offsets: (E, 3) float64 OFFSET of each End Site from its joint [file units].
    """

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_site_parents: tuple[int, ...] = ()
    end_site_offsets: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        names = tuple(str(n) for n in self.names)
        J = len(names)
        if J == 0:
            raise InputError("a BVH hierarchy needs at least one joint, got none")
        if len(set(names)) != J:
            dup = sorted({n for n in names if names.count(n) > 1})
            raise InputError(f"BVH joint names must be unique, found duplicates {dup}")
        if any(not n or any(c.isspace() for c in n) for n in names):
            raise InputError(f"BVH joint names must be non-empty without spaces, got {list(names)}")
        parents = tuple(int(p) for p in self.parents)
        if len(parents) != J or parents[0] != -1 or any(not 0 <= p < j for j, p in enumerate(parents) if j):
            raise InputError(f"BVH parents must be -1 for joint 0 and precede each joint, got {list(parents)}")
        offsets = np.asarray(self.offsets, dtype=np.float64)
        if offsets.shape != (J, 3) or not np.isfinite(offsets).all():
            raise InputError(f"BVH offsets must be ({J}, 3) finite numbers, got shape {offsets.shape}")
        if len(self.channels) != J:
            raise InputError(f"BVH channels must list {J} joints, got {len(self.channels)}")
        channels = tuple(tuple(_canon_channel(c, names[j]) for c in ch) for j, ch in enumerate(self.channels))
        for j, ch in enumerate(channels):
            pos = [c for c in ch if c in POSITION_CHANNELS]
            if len(set(pos)) != len(pos):
                raise InputError(f"BVH joint {names[j]!r} repeats a position channel: {list(ch)}")
        es_parents = tuple(int(p) for p in self.end_site_parents)
        if any(not 0 <= p < J for p in es_parents):
            raise InputError(f"BVH End Site parents must be joint indices below {J}, got {list(es_parents)}")
        es_offsets = np.asarray(self.end_site_offsets, dtype=np.float64).reshape(-1, 3)
        if len(es_offsets) != len(es_parents) or not np.isfinite(es_offsets).all():
            raise InputError(f"BVH End Site offsets must be ({len(es_parents)}, 3) finite numbers")
        set_("names", names)
        set_("parents", parents)
        set_("offsets", offsets)
        set_("channels", channels)
        set_("end_site_parents", es_parents)
        set_("end_site_offsets", es_offsets)

    @property
    def num_joints(self) -> int:
        return len(self.names)

    @property
    def num_end_sites(self) -> int:
        return len(self.end_site_parents)

    @cached_property
    def channel_starts(self) -> np.ndarray:
        """(J + 1,) first value column of each joint; the last entry is the channel count C."""
        return np.concatenate([[0], np.cumsum([len(c) for c in self.channels])]).astype(np.int64)

    @property
    def num_channels(self) -> int:
        return int(self.channel_starts[-1])

    def channel_slice(self, j: int) -> slice:
        """The value columns of joint `j`."""
        return slice(int(self.channel_starts[j]), int(self.channel_starts[j + 1]))

    def index(self, name: str) -> int:
        """The index of joint `name`; the error lists the joints."""
        try:
            return self.names.index(name)
        except ValueError:
            raise InputError(f"BVH has no joint {name!r}; joints are: {', '.join(self.names)}") from None

    def rest_positions(self, *, end_sites: bool = False) -> np.ndarray:
        """(J, 3) or (J + E, 3) positions of the rest pose (all channels zero but OFFSETs) [file units]."""
        J = self.num_joints
        fk = forward_kinematics(self, np.tile([1.0, 0, 0, 0], (1, J, 1)), self.offsets[None], end_sites=end_sites)
        return fk.positions[0] if not end_sites else np.concatenate([fk.positions[0], fk.end_sites[0]])


@dataclasses.dataclass(frozen=True, eq=False)
class BvhMotion:
    """A BVH file: hierarchy, frame time and channel values.

    Attributes:
      hierarchy: the joints.
      frame_time: time between frames [s].
      values: (N, C) float64 channel values, joint after joint (``hierarchy.channel_slice``);
        rotations in degrees, positions in file units.
    """

    hierarchy: BvhHierarchy
    frame_time: float
    values: np.ndarray

    def __post_init__(self) -> None:
        ft = float(self.frame_time)
        if not math.isfinite(ft) or ft <= 0:
            raise InputError(f"BVH frame time must be a positive number of seconds, got {self.frame_time!r}")
        v = np.asarray(self.values, dtype=np.float64)
        C = self.hierarchy.num_channels
        if v.ndim != 2 or v.shape[1] != C:
            raise InputError(f"BVH values must have shape (N, {C}) for this hierarchy, got {v.shape}")
        bad = ~np.isfinite(v)
        if bad.any():
            n, c = np.argwhere(bad)[0]
            raise InputError(f"BVH values hold NaN or infinity (first in frame {n}, channel {c})")
        object.__setattr__(self, "frame_time", ft)
        object.__setattr__(self, "values", v)

    @property
    def num_frames(self) -> int:
        return int(self.values.shape[0])

    @property
    def fps(self) -> float:
        """Frames per second [1/s]."""
        return 1.0 / self.frame_time

    def slice_frames(self, start: int = 0, stop: int | None = None) -> BvhMotion:
        """The motion restricted to frames ``start:stop``."""
        return dataclasses.replace(self, values=self.values[start:stop])


def _canon_channel(c: str, joint: str) -> str:
    try:
        return _CHANNEL_CANON[str(c).lower()]
    except KeyError:
        raise InputError(
            f"BVH joint {joint!r}: unknown channel {c!r}; expected one of "
            f"{', '.join(POSITION_CHANNELS + ROTATION_CHANNELS)}"
        ) from None


# Parsing -----------------------------------------------------------------------------------------


class _Tokens:
    """Whitespace tokens of the hierarchy section, with line numbers for error messages."""

    def __init__(self, lines: list[str], path: str) -> None:
        self.items = [(tok, i + 1) for i, line in enumerate(lines) for tok in line.split()]
        self.pos = 0
        self.path = path

    def peek(self) -> str | None:
        return self.items[self.pos][0] if self.pos < len(self.items) else None

    def line(self) -> int:
        return self.items[min(self.pos, len(self.items) - 1)][1] if self.items else 1

    def next(self, what: str) -> str:
        if self.pos >= len(self.items):
            raise InputError(f"{self.path}: the file ends inside the HIERARCHY section; expected {what}")
        tok = self.items[self.pos][0]
        self.pos += 1
        return tok

    def expect(self, word: str) -> None:
        line = self.line()
        tok = self.next(repr(word))
        if tok.upper() != word.upper():
            raise InputError(f"{self.path}:{line}: expected {word!r}, found {tok!r}")

    def number(self, what: str) -> float:
        line = self.line()
        tok = self.next(what)
        try:
            x = float(tok)
        except ValueError:
            raise InputError(f"{self.path}:{line}: expected a number for {what}, found {tok!r}") from None
        if not math.isfinite(x):
            raise InputError(f"{self.path}:{line}: {what} must be finite, found {tok!r}")
        return x

    def count(self, what: str) -> int:
        line = self.line()
        tok = self.next(what)
        if not tok.isdigit():
            raise InputError(f"{self.path}:{line}: expected a whole number for {what}, found {tok!r}")
        return int(tok)


def _parse_hierarchy(lines: list[str], path: str) -> BvhHierarchy:
    t = _Tokens(lines, path)
    t.expect("HIERARCHY")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[tuple[float, float, float]] = []
    channels: list[tuple[str, ...]] = []
    es_parents: list[int] = []
    es_offsets: list[tuple[float, float, float]] = []

    def offset(owner: str) -> tuple[float, float, float]:
        t.expect("OFFSET")
        return (t.number(f"{owner} OFFSET x"), t.number(f"{owner} OFFSET y"), t.number(f"{owner} OFFSET z"))

    def joint(parent: int) -> None:
        line = t.line()
        name = t.next("a joint name")
        if name in ("{", "}"):
            raise InputError(f"{path}:{line}: expected a joint name, found {name!r}")
        j = len(names)
        names.append(name)
        parents.append(parent)
        t.expect("{")
        offsets.append(offset(f"joint {name!r}"))
        ch: tuple[str, ...] = ()
        if (t.peek() or "").upper() == "CHANNELS":
            t.next("CHANNELS")
            n = t.count(f"the channel count of joint {name!r}")
            line = t.line()
            ch = tuple(t.next(f"{n} channel names of joint {name!r}") for _ in range(n))
            for c in ch:
                if c.lower() not in _CHANNEL_CANON:
                    raise InputError(
                        f"{path}:{line}: joint {name!r} has {n} channels but {c!r} is not a channel name "
                        f"(expected {', '.join(POSITION_CHANNELS + ROTATION_CHANNELS)})"
                    )
        channels.append(ch)
        while True:
            line = t.line()
            tok = t.next(f"JOINT, End Site or '}}' closing joint {name!r}")
            up = tok.upper()
            if up == "}":
                return
            if up == "JOINT":
                joint(j)
            elif up == "END":
                t.expect("Site")
                t.expect("{")
                es_offsets.append(offset(f"End Site of {name!r}"))
                es_parents.append(j)
                t.expect("}")
            else:
                raise InputError(f"{path}:{line}: expected JOINT, End Site or '}}' in joint {name!r}, found {tok!r}")

    t.expect("ROOT")
    joint(-1)
    if t.peek() is not None:
        raise InputError(
            f"{path}:{t.line()}: expected MOTION after the root joint's '}}', found {t.peek()!r} "
            "(files with several ROOT joints are not supported)"
        )
    try:
        return BvhHierarchy(
            names=tuple(names),
            parents=tuple(parents),
            offsets=np.asarray(offsets, dtype=np.float64),
            channels=tuple(channels),
            end_site_parents=tuple(es_parents),
            end_site_offsets=np.asarray(es_offsets, dtype=np.float64).reshape(-1, 3),
        )
    except InputError as e:
        raise InputError(f"{path}: {e}") from None


_FRAMES = re.compile(r"^\s*Frames\s*:\s*(\S+)\s*$", re.IGNORECASE)
_FRAME_TIME = re.compile(r"^\s*Frame\s+Time\s*:\s*(\S+)\s*$", re.IGNORECASE)


def read_bvh(path: str | os.PathLike) -> BvhMotion:
    """Reads a BVH file.

    Returns:
      The motion: hierarchy (file units and axes), frame time [s] and (N, C) channel values.

    Raises:
      InputError: for a missing, unreadable, truncated or malformed file, a frame whose value count does
        not match the hierarchy's channel count, text where numbers belong, NaN or infinite values. The
        message names the line and says what was expected and what was found.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: {'is a folder, expected' if path.is_dir() else 'no such'} BVH file")
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError:
        try:
            text = path.read_text(encoding="latin-1")
        except OSError as e:
            raise InputError(f"{path}: cannot read ({e.strerror or e})") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read ({e.strerror or e})") from None
    lines = text.splitlines()
    if not any(line.strip() for line in lines):
        raise InputError(f"{path}: the file is empty; expected a BVH file starting with HIERARCHY")
    first = next(line for line in lines if line.strip()).strip()
    if first.upper() != "HIERARCHY":
        raise InputError(f"{path}: not a BVH file: expected 'HIERARCHY' on the first line, found {first[:40]!r}")
    motion_at = next((i for i, line in enumerate(lines) if line.strip().upper() == "MOTION"), None)
    if motion_at is None:
        _parse_hierarchy(lines, str(path))  # says where a file cut inside its hierarchy ends
        raise InputError(f"{path}: no MOTION section after the hierarchy (the file is truncated?)")
    hierarchy = _parse_hierarchy(lines[:motion_at], str(path))

    rest = [(i + 1, line) for i, line in enumerate(lines) if i > motion_at and line.strip()]
    if len(rest) < 2:
        raise InputError(f"{path}: the MOTION section needs 'Frames:' and 'Frame Time:' lines (file truncated?)")
    (ln_f, frames_line), (ln_t, time_line) = rest[0], rest[1]
    m = _FRAMES.match(frames_line)
    if not m or not m.group(1).isdigit():
        raise InputError(f"{path}:{ln_f}: expected 'Frames: <count>', found {frames_line.strip()[:40]!r}")
    n_frames = int(m.group(1))
    m = _FRAME_TIME.match(time_line)
    try:
        frame_time = float(m.group(1)) if m else float("nan")
    except ValueError:
        frame_time = float("nan")
    if not math.isfinite(frame_time) or frame_time <= 0:
        raise InputError(
            f"{path}:{ln_t}: expected 'Frame Time: <seconds>' with a positive number, found {time_line.strip()[:40]!r}"
        )
    data = rest[2:]
    C = hierarchy.num_channels
    if len(data) != n_frames:
        more = "truncated?" if len(data) < n_frames else "extra lines after the last frame?"
        raise InputError(f"{path}: the header says Frames: {n_frames} but {len(data)} frame lines follow ({more})")
    if n_frames == 0:
        raise InputError(f"{path}: the file has no frames (Frames: 0)")
    values = _parse_values(data, C, str(path))
    return BvhMotion(hierarchy=hierarchy, frame_time=frame_time, values=values)


def _parse_values(data: list[tuple[int, str]], C: int, path: str) -> np.ndarray:
    rows = [line.split() for _, line in data]
    for (ln, _), row in zip(data, rows, strict=True):
        if len(row) != C:
            raise InputError(
                f"{path}:{ln}: a frame has {len(row)} values but the hierarchy has {C} channels "
                "(truncated line, or channel counts that do not match the hierarchy)"
            )
    try:
        values = np.asarray(rows, dtype=np.float64).reshape(len(rows), C)
    except ValueError:
        for (ln, _), row in zip(data, rows, strict=True):
            for k, tok in enumerate(row):
                try:
                    float(tok)
                except ValueError:
                    raise InputError(f"{path}:{ln}: value {k + 1} must be a number, found {tok[:20]!r}") from None
        raise
    bad = ~np.isfinite(values)
    if bad.any():
        n, c = np.argwhere(bad)[0]
        raise InputError(f"{path}:{data[n][0]}: value {c + 1} is {float(values[n, c])}; BVH values must be finite")
    return values


# Writing -----------------------------------------------------------------------------------------


def _fmt(x: float) -> str:
    s = f"{x:.10g}"
    return "0" if s == "-0" else s


def bvh_text(motion: BvhMotion) -> str:
    """The BVH file text of `motion`.

    Joints are written depth-first; a hierarchy whose joints are not in depth-first order reads back
    with the same joints in depth-first order (the channel values follow their joints).
    """
    h = motion.hierarchy
    children: list[list[int]] = [[] for _ in range(h.num_joints)]
    for j, p in enumerate(h.parents):
        if p >= 0:
            children[p].append(j)
    sites: list[list[int]] = [[] for _ in range(h.num_joints)]
    for e, p in enumerate(h.end_site_parents):
        sites[p].append(e)
    out = ["HIERARCHY"]
    order: list[int] = []

    def write(j: int, depth: int) -> None:
        ind = "\t" * depth
        order.append(j)
        out.append(f"{ind}{'ROOT' if depth == 0 else 'JOINT'} {h.names[j]}")
        out.append(f"{ind}{{")
        out.append(f"{ind}\tOFFSET {' '.join(_fmt(x) for x in h.offsets[j])}")
        if h.channels[j]:
            out.append(f"{ind}\tCHANNELS {len(h.channels[j])} {' '.join(h.channels[j])}")
        for c in children[j]:
            write(c, depth + 1)
        for e in sites[j]:
            out.extend(
                [
                    f"{ind}\tEnd Site",
                    f"{ind}\t{{",
                    f"{ind}\t\tOFFSET {' '.join(_fmt(x) for x in h.end_site_offsets[e])}",
                    f"{ind}\t}}",
                ]
            )
        out.append(f"{ind}}}")

    write(0, 0)
    cols = np.concatenate([np.arange(h.channel_starts[j], h.channel_starts[j + 1]) for j in order]).astype(np.int64)
    out += ["MOTION", f"Frames: {motion.num_frames}", f"Frame Time: {_fmt(motion.frame_time)}"]
    out += [" ".join(_fmt(x) for x in row) for row in motion.values[:, cols]]
    return "\n".join(out) + "\n"


def write_bvh(motion: BvhMotion, path: str | os.PathLike, *, overwrite: bool = False) -> Path:
    """Writes `motion` as a BVH file, atomically; returns the path.

    Values are written with 10 significant digits, so read, write, read keeps joint positions to
    about 1e-9 of their magnitude.

    Raises:
      OutputExistsError: if `path` exists and `overwrite` is false.
    """
    text = bvh_text(motion)
    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_text(text)
    return Path(path)


# Local transforms and forward kinematics ---------------------------------------------------------


def local_rotations(motion: BvhMotion) -> np.ndarray:
    """(N, J, 4) each joint's rotation relative to its parent, as (w, x, y, z) quaternions.

    Rotation channels are intrinsic rotations in channel order (``R = R_c1 @ R_c2 @ R_c3``).
    """
    h, v = motion.hierarchy, motion.values
    N = motion.num_frames
    quat = np.zeros((N, h.num_joints, 4))
    quat[..., 0] = 1.0
    for j, ch in enumerate(h.channels):
        cols = [h.channel_starts[j] + k for k, c in enumerate(ch) if c in ROTATION_CHANNELS]
        if not cols:
            continue
        seq = "".join(ch[k][0] for k, c in enumerate(ch) if c in ROTATION_CHANNELS)
        # scipy: upper-case axes are intrinsic, and it accepts 1-3 axes; longer lists compose.
        r = Rotation.identity(N)
        for a in range(0, len(seq), 3):
            r = r * Rotation.from_euler(seq[a : a + 3], v[:, cols[a : a + 3]], degrees=True)
        quat[:, j] = _xyzw_to_wxyz(r.as_quat())
    return quat


def local_translations(motion: BvhMotion) -> np.ndarray:
    """(N, J, 3) each joint's translation from its parent [file units]: OFFSET, position channels replacing."""
    h, v = motion.hierarchy, motion.values
    trans = np.repeat(h.offsets[None], motion.num_frames, axis=0)
    for j, ch in enumerate(h.channels):
        for k, c in enumerate(ch):
            if c in POSITION_CHANNELS:
                trans[:, j, POSITION_CHANNELS.index(c)] = v[:, h.channel_starts[j] + k]
    return trans


class Kinematics(NamedTuple):
    """Forward kinematics result.

    Attributes:
      positions: (N, J, 3) joint positions [file units, file axes].
      rotations: (N, J, 4) joint orientations in the file's world frame, (w, x, y, z).
      end_sites: (N, E, 3) End Site positions, or None where not asked for.
    """

    positions: np.ndarray
    rotations: np.ndarray
    end_sites: np.ndarray | None


def forward_kinematics(
    hierarchy: BvhHierarchy, quat: np.ndarray, trans: np.ndarray, *, end_sites: bool = False
) -> Kinematics:
    """World positions and orientations from local rotations and translations.

    Args:
      hierarchy: the joints (parents, End Sites).
      quat: (N, J, 4) local rotations (w, x, y, z), need not be normalized.
      trans: (N, J, 3) local translations from the parent [file units]; the root's is its world position.
      end_sites: also compute the End Site positions.
    """
    J = hierarchy.num_joints
    quat = np.asarray(quat, dtype=np.float64)
    trans = np.asarray(trans, dtype=np.float64)
    if quat.ndim != 3 or quat.shape[1:] != (J, 4):
        raise InputError(f"local rotations must have shape (N, {J}, 4), got {quat.shape}")
    if trans.shape != quat.shape[:2] + (3,):
        raise InputError(f"local translations must have shape {quat.shape[:2] + (3,)}, got {trans.shape}")
    N = quat.shape[0]
    R_local = Rotation.from_quat(_wxyz_to_xyzw(quat.reshape(-1, 4))).as_matrix().reshape(N, J, 3, 3)
    R_w = np.empty_like(R_local)
    p_w = np.empty((N, J, 3))
    for j, p in enumerate(hierarchy.parents):
        if p < 0:
            R_w[:, j], p_w[:, j] = R_local[:, j], trans[:, j]
        else:
            R_w[:, j] = R_w[:, p] @ R_local[:, j]
            p_w[:, j] = p_w[:, p] + np.einsum("nab,nb->na", R_w[:, p], trans[:, j])
    es = None
    if end_sites:
        par = np.asarray(hierarchy.end_site_parents, dtype=np.int64)
        es = p_w[:, par] + np.einsum("neab,eb->nea", R_w[:, par], hierarchy.end_site_offsets)
    rot_w = _xyzw_to_wxyz(Rotation.from_matrix(R_w.reshape(-1, 3, 3)).as_quat()).reshape(N, J, 4)
    return Kinematics(p_w, rot_w, es)


def bvh_positions(motion: BvhMotion, *, end_sites: bool = False) -> np.ndarray:
    """Joint positions of every frame [file units, file axes].

    Returns:
      (N, J, 3) joint positions; with `end_sites`, (N, J + E, 3): the joints, then the End Sites in the
      order of ``hierarchy.end_site_parents``.
    """
    fk = forward_kinematics(motion.hierarchy, local_rotations(motion), local_translations(motion), end_sites=end_sites)
    return fk.positions if not end_sites else np.concatenate([fk.positions, fk.end_sites], axis=1)


def motion_from_local(hierarchy: BvhHierarchy, quat: np.ndarray, trans: np.ndarray, *, frame_time: float) -> BvhMotion:
    """A BvhMotion whose channels reproduce local rotations and translations (the inverse of
    :func:`local_rotations` and :func:`local_translations`).

    Use it to export any animated hierarchy (a simulated humanoid, a resampled clip) as BVH: build a
    :class:`BvhHierarchy` with three rotation channels per joint (any order) and position channels
    where joints translate, then :func:`write_bvh`.

    Args:
      quat: (N, J, 4) local rotations (w, x, y, z).
      trans: (N, J, 3) local translations [file units]; only axes with position channels are stored.
      frame_time: time between frames [s].

    Raises:
      InputError: if a joint with fewer than three rotation channels would need a rotation about a
        missing axis (more than 1e-6 degrees).
    """
    J = hierarchy.num_joints
    quat = np.asarray(quat, dtype=np.float64)
    trans = np.asarray(trans, dtype=np.float64)
    if quat.ndim != 3 or quat.shape[1:] != (J, 4) or trans.shape != quat.shape[:2] + (3,):
        raise InputError(
            f"expected (N, {J}, 4) rotations and (N, {J}, 3) translations, got {quat.shape}, {trans.shape}"
        )
    N = quat.shape[0]
    values = np.zeros((N, hierarchy.num_channels))
    for j, ch in enumerate(hierarchy.channels):
        s = int(hierarchy.channel_starts[j])
        rot_k = [k for k, c in enumerate(ch) if c in ROTATION_CHANNELS]
        for k, c in enumerate(ch):
            if c in POSITION_CHANNELS:
                values[:, s + k] = trans[:, j, POSITION_CHANNELS.index(c)]
        r = Rotation.from_quat(_wxyz_to_xyzw(quat[:, j]))
        seq = "".join(ch[k][0] for k in rot_k)
        if len(seq) == 3 and seq[0] != seq[1] and seq[1] != seq[2]:
            with warnings.catch_warnings():  # at gimbal lock scipy picks one of the exact solutions
                warnings.filterwarnings("ignore", "Gimbal lock", UserWarning)
                values[:, [s + k for k in rot_k]] = r.as_euler(seq, degrees=True)
            continue
        if len(seq) > 3 or (len(seq) >= 2 and len(set(seq)) < len(seq)):
            raise InputError(f"joint {hierarchy.names[j]!r}: cannot write rotations into channels {list(ch)}")
        full = seq + "".join(a for a in "XYZ" if a not in seq)
        ang = r.as_euler(full, degrees=True) if len(seq) else np.zeros((N, 3))
        rest = ang[:, len(seq) :]
        if len(seq) == 0:
            rest = np.degrees(r.magnitude())[:, None]
        if np.abs(rest).max(initial=0.0) > 1e-6:
            raise InputError(
                f"joint {hierarchy.names[j]!r} has rotation channels {list(seq)} only but its rotation "
                f"needs up to {np.abs(rest).max():.3g} degrees about other axes"
            )
        values[:, [s + k for k in rot_k]] = ang[:, : len(seq)]
    return BvhMotion(hierarchy=hierarchy, frame_time=frame_time, values=values)


# Resampling --------------------------------------------------------------------------------------


def resample_times(num_frames: int, frame_time: float, fps: float) -> np.ndarray:
    """(M,) target times [s] at `fps` covering a clip of `num_frames` frames ``frame_time`` apart.

    A last target within 1e-3 frames past the end counts as the end: BVH frame times are rounded
    (``Frame Time: .0083333`` for 1/120 s).
    """
    duration = (num_frames - 1) * frame_time
    return np.arange(int(math.floor(duration * fps + 1e-3)) + 1) / fps


def resample_local(
    quat: np.ndarray, trans: np.ndarray, *, frame_time: float, fps: float
) -> tuple[np.ndarray, np.ndarray]:
    """Resamples local rotations by slerp and translations linearly to a new frame rate.

    Args:
      quat: (N, J, 4) local rotations (w, x, y, z) at times ``k * frame_time``.
      trans: (N, J, 3) local translations at the same times.
      frame_time: source time between frames [s].
      fps: target frames per second [1/s].

    Returns:
      (M, J, 4) rotations and (M, J, 3) translations at ``resample_times(N, frame_time, fps)``.
    """
    N, J = quat.shape[:2]
    t_src = np.arange(N) * frame_time
    t_dst = np.minimum(resample_times(N, frame_time, fps), t_src[-1])
    if N == 1:
        return quat.copy(), trans.copy()
    q_out = np.empty((len(t_dst), J, 4))
    for j in range(J):
        slerp = Slerp(t_src, Rotation.from_quat(_wxyz_to_xyzw(quat[:, j])))
        q_out[:, j] = _xyzw_to_wxyz(slerp(t_dst).as_quat())
    flat = trans.reshape(N, -1)
    t_out = np.stack([np.interp(t_dst, t_src, flat[:, c]) for c in range(flat.shape[1])], axis=1)
    return q_out, t_out.reshape(len(t_dst), J, 3)


def resample_bvh(motion: BvhMotion, fps: float) -> BvhMotion:
    """`motion` at `fps` frames per second: rotations slerped, translations linearly interpolated."""
    q, t = resample_local(local_rotations(motion), local_translations(motion), frame_time=motion.frame_time, fps=fps)
    return motion_from_local(motion.hierarchy, q, t, frame_time=1.0 / fps)


# Helpers -----------------------------------------------------------------------------------------


def _xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def _wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def hierarchy_from_parents(
    names: Sequence[str],
    parents: Sequence[int],
    offsets: np.ndarray,
    *,
    rotation_order: str = "ZYX",
    root_position: bool = True,
    end_site_parents: Sequence[int] = (),
    end_site_offsets: np.ndarray | None = None,
) -> BvhHierarchy:
    """A hierarchy with the same rotation channels on every joint and position channels on the root.

    Args:
      offsets: (J, 3) offset of each joint from its parent [file units].
      rotation_order: three distinct axes, e.g. ``"ZYX"`` for ``Zrotation Yrotation Xrotation``.
    """
    order = rotation_order.upper()
    if len(order) != 3 or set(order) != set("XYZ"):
        raise InputError(f"rotation_order must be a permutation of XYZ, got {rotation_order!r}")
    rot = tuple(f"{a}rotation" for a in order)
    chans = tuple((POSITION_CHANNELS + rot) if (j == 0 and root_position) else rot for j in range(len(names)))
    return BvhHierarchy(
        names=tuple(names),
        parents=tuple(parents),
        offsets=np.asarray(offsets, dtype=np.float64),
        channels=chans,
        end_site_parents=tuple(end_site_parents),
        end_site_offsets=np.zeros((0, 3)) if end_site_offsets is None else end_site_offsets,
    )
