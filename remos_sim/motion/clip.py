"""The two-person clip and its motion file (``.npz``, SPEC "The motion file").

A :class:`PairClip` holds world joint positions [m] (Z up) of the actor and, where known, the
reactor, with the skeleton, the frame rate and every other key of the file. Loading checks keys,
shapes, dtypes, finite values and the skeleton; saving is atomic and never drops a key it was given.
"""

from __future__ import annotations

import dataclasses
import json
import os
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from remos_sim.errors import InputError, RemosError
from remos_sim.fileio import atomic_path
from remos_sim.skeleton import Skeleton, resolve_skeleton

PERSONS = ("actor", "reactor")  # a pair's two persons, in the order of every per-person array and table

REQUIRED_KEYS = ("actor", "fps", "joint_names", "parents", "skeleton", "body_only")
# Keys with a meaning of their own; any other key is kept in `extras` as read.
_OWN_KEYS = REQUIRED_KEYS + ("reactor", "reactor_samples", "meta_json", "rest_offsets")
# Extra keys whose shape SPEC fixes: (N, J, 3) joint positions.
_JOINT_KEYS = ("actor_sim", "reactor_sim")


@dataclasses.dataclass(frozen=True, eq=False)
class PairClip:
    """One two-person clip.

    Attributes:
      actor: (N, J, 3) float32 world joint positions of the actor [m], Z up.
      skeleton: the skeleton of both persons.
      fps: frames per second [1/s].
      body_only: True where the clip has no real finger motion (the hand stage is skipped).
      reactor: (N, J, 3) float32 world joint positions of the reactor [m], or None (actor only).
      reactor_samples: (S, N, J, 3) float32 sampled reactions, or None; `reactor` is then sample 0.
      extras: every other array of the file (``actor_sim``, ``actor_qpos``, ...), kept as read.
      meta: the decoded ``meta_json``: what made the file (a ``history`` list of stage records).
    """

    actor: np.ndarray
    skeleton: Skeleton
    fps: float
    body_only: bool
    reactor: np.ndarray | None = None
    reactor_samples: np.ndarray | None = None
    extras: Mapping[str, np.ndarray] = dataclasses.field(default_factory=dict)
    meta: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        set_("actor", _joints("actor", self.actor, self.skeleton.num_joints))
        N = self.actor.shape[0]
        if self.reactor is not None:
            set_("reactor", _joints("reactor", self.reactor, self.skeleton.num_joints, N))
        if self.reactor_samples is not None:
            s = np.asarray(self.reactor_samples)
            if s.ndim != 4:
                raise InputError(f"reactor_samples must have shape (S, N, J, 3), got {s.shape}")
            set_("reactor_samples", np.stack([_joints("reactor_samples", x, self.skeleton.num_joints, N) for x in s]))
        fps = float(self.fps)
        if not np.isfinite(fps) or fps <= 0:
            raise InputError(f"fps must be a positive number, got {self.fps!r}")
        set_("fps", fps)
        set_("body_only", bool(self.body_only))
        for k in _JOINT_KEYS:
            if k in self.extras:
                _joints(k, self.extras[k], self.skeleton.num_joints)
        set_("extras", dict(self.extras))
        set_("meta", dict(self.meta))

    @property
    def num_frames(self) -> int:
        return int(self.actor.shape[0])

    @property
    def duration(self) -> float:
        """Clip length [s]: frames over rate."""
        return self.num_frames / self.fps

    @property
    def actor_only(self) -> bool:
        return self.reactor is None

    def replace(self, **changes: Any) -> PairClip:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def with_record(self, verb: str, **fields: Any) -> PairClip:
        """A copy whose meta ``history`` ends with a record of the stage that made it."""
        meta = dict(self.meta)
        meta["history"] = [*meta.get("history", []), provenance(verb, **fields)]
        return self.replace(meta=meta)


def provenance(verb: str, **fields: Any) -> dict[str, Any]:
    """A record of what made a file: verb, package version, and the given fields (JSON-safe)."""
    from remos_sim import __version__

    return {"verb": verb, "version": __version__, **json.loads(json.dumps(fields, default=str))}


def _joints(key: str, x: Any, J: int, N: int | None = None) -> np.ndarray:
    a = np.asarray(x)
    if a.dtype.kind not in "fiu":
        raise InputError(f"{key} must hold numbers, got dtype {a.dtype}")
    if a.ndim != 3 or a.shape[1] != J or a.shape[2] != 3:
        raise InputError(f"{key} must have shape (N, {J}, 3), got {a.shape}")
    if a.shape[0] < 1:
        raise InputError(f"{key} has no frames")
    if N is not None and a.shape[0] != N:
        raise InputError(f"{key} must have {N} frames like the actor, got {a.shape[0]}")
    bad = ~np.isfinite(a)
    if bad.any():
        n = int(np.flatnonzero(bad.any(axis=(1, 2)))[0])
        raise InputError(f"{key} holds NaN or infinite values (first in frame {n})")
    return a.astype(np.float32, copy=False)


def _scalar(data: Mapping[str, np.ndarray], key: str, kind: str, path: Path) -> Any:
    a = data[key]
    if a.shape != () or a.dtype.kind not in kind:
        raise InputError(f"{path}: {key} must be a scalar of kind {kind!r}, got shape {a.shape} dtype {a.dtype}")
    return a.item()


def load_pair(path: str | os.PathLike) -> PairClip:
    """Reads and validates a motion file.

    Raises:
      InputError: for a missing or malformed file; the message names the key and what was expected.
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path}: is a folder; expected a motion file (.npz)")
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    with open(path, "rb") as f:
        head = f.read(16)
    if head.lstrip().upper().startswith(b"HIERARCHY") or path.suffix.lower() == ".bvh":
        raise InputError(f"{path}: is a BVH file; convert it to a motion file first: "
                         f"remos-sim convert {path} [REACTOR.bvh] -o {path.stem}.npz")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as e:
        raise InputError(f"{path}: not a readable .npz motion file ({e})") from None
    missing = [k for k in REQUIRED_KEYS if k not in data]
    if missing:
        hint = (f"; joint positions from another tool are imported with: remos-sim import joints {path} -o DIR"
                if "joint_names" not in data or "skeleton" not in data else "")
        raise InputError(f"{path}: missing keys {missing}; a motion file needs {list(REQUIRED_KEYS)}{hint}")
    for key in ("actor", "reactor", "reactor_samples", *_JOINT_KEYS):
        # integer joint positions are metres truncated (or another unit): a pose nobody meant, tracked without a word
        if key in data and data[key].dtype.kind != "f":
            raise InputError(f"{path}: {key} must hold floating-point joint positions [m], got dtype "
                             f"{data[key].dtype}; convert it with astype(np.float32) after scaling to metres")
    names, parents = data["joint_names"], data["parents"]
    if names.ndim != 1 or names.dtype.kind not in "US":
        raise InputError(f"{path}: joint_names must be a (J,) string array, got {names.shape} {names.dtype}")
    if parents.ndim != 1 or parents.dtype.kind not in "iu" or len(parents) != len(names):
        raise InputError(
            f"{path}: parents must be ({len(names)},) integers like joint_names, got {parents.shape} {parents.dtype}"
        )
    rest = data.get("rest_offsets")
    if rest is not None and (rest.shape != (len(names), 3) or rest.dtype.kind != "f"):
        raise InputError(f"{path}: rest_offsets must be ({len(names)}, 3) floats like joint_names, got "
                         f"{rest.shape} {rest.dtype}")
    try:
        skeleton = resolve_skeleton(str(_scalar(data, "skeleton", "US", path)), names.tolist(), parents.tolist(),
                                    rest_offsets=rest)
        meta = json.loads(str(data["meta_json"])) if "meta_json" in data else {}
        return PairClip(
            actor=data["actor"],
            skeleton=skeleton,
            fps=_scalar(data, "fps", "fiu", path),
            body_only=_scalar(data, "body_only", "b", path),
            reactor=data.get("reactor"),
            reactor_samples=data.get("reactor_samples"),
            extras={k: v for k, v in data.items() if k not in _OWN_KEYS},
            meta=meta,
        )
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: meta_json is not valid JSON ({e})") from None
    except RemosError as e:
        raise type(e)(f"{path}: {e}") from None


def clip_arrays(clip: PairClip) -> dict[str, np.ndarray]:
    """The clip as the arrays of its motion file."""
    out: dict[str, np.ndarray] = {
        "actor": clip.actor.astype(np.float32),
        "fps": np.asarray(clip.fps, dtype=np.float32),
        "joint_names": np.asarray(clip.skeleton.joint_names),
        "parents": clip.skeleton.parents_array,
        "skeleton": np.asarray(clip.skeleton.name),
        "body_only": np.asarray(clip.body_only),
        "meta_json": np.asarray(json.dumps(clip.meta)),
    }
    if clip.skeleton.rest_offsets is not None:  # float64: read back, the skeleton is the same
        out["rest_offsets"] = np.asarray(clip.skeleton.rest_offsets, dtype=np.float64)
    if clip.reactor is not None:
        out["reactor"] = clip.reactor.astype(np.float32)
    if clip.reactor_samples is not None:
        out["reactor_samples"] = clip.reactor_samples.astype(np.float32)
    out.update(clip.extras)
    return out


def save_pair(clip: PairClip, path: str | os.PathLike, *, overwrite: bool = False, compress: bool = True) -> Path:
    """Writes `clip` to `path` atomically; returns the path.

    Raises:
      OutputExistsError: if `path` exists and `overwrite` is false.
    """
    save = np.savez_compressed if compress else np.savez
    with atomic_path(path, overwrite=overwrite) as tmp, open(tmp, "wb") as f:
        save(f, **clip_arrays(clip))
    return Path(path)
