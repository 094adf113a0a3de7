"""Plain joint arrays: any ``.npz`` (or ``.npy``) holding two (N, J, 3) arrays, to pair files.

Sources: one file, or a folder of files (``SRC/*.npz``, written to ``all/``), or a folder of split
folders (``SRC/<split>/*.npz``, each written to its split).

- ``.npz``: the actor under `actor_key` (default ``actor``), the reactor under `reactor_key`
  (``reactor``), the joint names under `names_key` (``joint_names``), optionally the parents under
  `parents_key` (``parents``) and the rate under ``fps``.
- ``.npy``: one (2, N, J, 3) array, actor first; names and parents come from the configuration.

The skeleton: `skeleton` where named (a known skeleton, e.g. ``smplh22``, whose joint names the file's
must match); else, where the names are SMPL's (``pelvis``, ``left_hip`` ... or ``L_Hip`` style), in
any order, the joints are reordered onto ``smplh22`` / ``smplh52``; else a generic skeleton from the
names and the parents (from the file or the configuration; without parents the import fails, since
a tree cannot be guessed from names alone).
"""

from __future__ import annotations

import dataclasses
import json
import re
import zipfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from remos_sim.datasets.common import ClipData, ClipTask, ImportPlan, rel, to_z_up
from remos_sim.errors import InputError, SkeletonError
from remos_sim.motion.units import unit_scale
from remos_sim.skeleton import SKELETONS, SMPLH22, SMPLH52, Skeleton


@dataclasses.dataclass(frozen=True, kw_only=True)
class JointsConfig:
    """How plain joint arrays become pair files.

    Attributes:
      actor_key, reactor_key, names_key, parents_key: npz keys.
      names: joint names where the files hold none (or a .npy source).
      parents: parent indices where the files hold none.
      skeleton: a known skeleton name to use; None to decide from the names.
      units: units of the arrays: m, cm, mm or inch.
      up: the up axis of the arrays: z or y (converted to Z up).
      fps: frames per second [1/s]; None to read ``fps`` from the files.
      body_only: None: true where the skeleton has no finger joints.
    """

    actor_key: str = "actor"
    reactor_key: str = "reactor"
    names_key: str = "joint_names"
    parents_key: str = "parents"
    names: tuple[str, ...] | None = None
    parents: tuple[int, ...] | None = None
    skeleton: str | None = None
    units: str = "m"
    up: str = "z"
    fps: float | None = None
    body_only: bool | None = None

    def __post_init__(self) -> None:
        unit_scale(self.units)
        if self.up not in ("z", "y"):
            raise InputError(f"up axis must be z or y, got {self.up!r}")
        if self.fps is not None and not self.fps > 0:
            raise InputError(f"fps must be positive, got {self.fps}")


def smpl_name(name: str) -> str:
    """An SMPL-style joint name in smplh52's spelling: ``L_Hip`` -> ``left_hip``, ``Spine1`` -> ``spine1``."""
    n = name.strip().lower()
    n = re.sub(r"^l_", "left_", n)
    n = re.sub(r"^r_", "right_", n)
    return n


def match_smpl(names: Sequence[str]) -> tuple[Skeleton, np.ndarray] | None:
    """(smplh22 or smplh52, (J,) file column of each skeleton joint) where `names` are SMPL's, else None."""
    norm = [smpl_name(n) for n in names]
    for skel in (SMPLH22, SMPLH52):
        if sorted(norm) == sorted(skel.joint_names) and len(set(norm)) == len(norm):
            return skel, np.asarray([norm.index(n) for n in skel.joint_names], dtype=np.int64)
    return None


@dataclasses.dataclass(frozen=True)
class _File:
    actor: np.ndarray
    reactor: np.ndarray
    names: tuple[str, ...] | None
    parents: tuple[int, ...] | None
    fps: float | None


def read_file(path: Path, config: JointsConfig) -> _File:
    """The arrays of one source file, checked for shape (no unit or axis conversion yet)."""
    if path.suffix == ".npy":
        try:
            x = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as e:
            raise InputError(f"{path}: not a readable .npy array ({e})") from None
        if x.ndim != 4 or x.shape[0] != 2 or x.shape[3] != 3:
            raise InputError(f"{path}: a .npy source must be one (2, N, J, 3) array (actor, reactor), got {x.shape}")
        return _File(_pos(path, "[0]", x[0]), _pos(path, "[1]", x[1]), None, None, None)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as e:
        raise InputError(f"{path}: not a readable .npz file ({e})") from None
    for key in (config.actor_key, config.reactor_key):
        if key not in data:
            raise InputError(f"{path}: no array {key!r}; the file has {sorted(data)} (see --actor-key/--reactor-key)")
    a = _pos(path, config.actor_key, data[config.actor_key])
    r = _pos(path, config.reactor_key, data[config.reactor_key])
    if a.shape != r.shape:
        raise InputError(f"{path}: {config.actor_key} is {a.shape} and {config.reactor_key} is {r.shape}; "
                         "the two persons must have the same frames and joints")  # fmt: skip
    names = parents = fps = None
    if config.names_key in data:
        n = data[config.names_key]
        if n.ndim != 1 or n.dtype.kind not in "US":
            raise InputError(f"{path}: {config.names_key} must be a (J,) string array, got {n.shape} {n.dtype}")
        names = tuple(str(s) for s in n.tolist())
    if config.parents_key in data:
        p = data[config.parents_key]
        if p.ndim != 1 or p.dtype.kind not in "iu":
            raise InputError(f"{path}: {config.parents_key} must be a (J,) integer array, got {p.shape} {p.dtype}")
        parents = tuple(int(v) for v in p.tolist())
    if "fps" in data:
        f = data["fps"]
        if f.shape != () or f.dtype.kind not in "fiu":
            raise InputError(f"{path}: fps must be a number, got shape {f.shape} dtype {f.dtype}")
        fps = float(f)
    return _File(a, r, names, parents, fps)


def _pos(path: Path, key: str, x: np.ndarray) -> np.ndarray:
    if x.dtype.kind not in "fiu" or x.ndim != 3 or x.shape[2] != 3 or x.shape[0] < 1:
        raise InputError(f"{path}: {key} must be an (N, J, 3) array of joint positions, got {x.shape} {x.dtype}")
    return x


def _sources(src: Path) -> list[tuple[str, Path]]:
    """(split, file) of every source file."""
    if src.is_file():
        return [("all", src)]
    if not src.is_dir():
        raise InputError(f"{src}: no such file or folder")
    top = sorted(p for p in src.iterdir() if p.suffix in (".npz", ".npy") and p.is_file())
    subs = sorted(d for d in src.iterdir() if d.is_dir() and not d.name.startswith("."))
    nested = [(d.name, p) for d in subs for p in sorted(d.iterdir()) if p.suffix in (".npz", ".npy") and p.is_file()]
    if top and nested:
        raise InputError(f"{src}: holds both files and split folders; use one layout")
    out = [("all", p) for p in top] or nested
    if not out:
        raise InputError(f"{src}: no .npz or .npy files (in it or in split folders)")
    return out


def _skeleton(first: _File, path: Path, config: JointsConfig) -> tuple[Skeleton, np.ndarray | None, str]:
    """The skeleton, the column order (None: as in the file) and how it was chosen."""
    J = first.actor.shape[1]
    names = config.names or first.names
    parents = config.parents or first.parents
    if config.skeleton:
        if config.skeleton not in SKELETONS:
            raise SkeletonError(f"unknown skeleton {config.skeleton!r}; known: {', '.join(sorted(SKELETONS))}")
        skel = SKELETONS[config.skeleton]
        if skel.num_joints != J:
            raise SkeletonError(f"{path}: skeleton {skel.name} has {skel.num_joints} joints, the arrays have {J}")
        if names is not None:
            m = match_smpl(names) if skel in (SMPLH22, SMPLH52) else None
            if m is not None and m[0] is skel:
                return skel, m[1], f"{skel.name} (named; joints matched by SMPL name)"
            skel.check_matches(names, skel.parents)
        return skel, None, f"{skel.name} (named)"
    if names is None:
        raise InputError(
            f"{path}: no joint names (expected a {config.names_key!r} array, --names, or --skeleton NAME)"
        )
    if len(names) != J:
        raise InputError(f"{path}: {len(names)} joint names for {J} joints")
    m = match_smpl(names)
    if m is not None:
        return m[0], m[1], f"{m[0].name} (the joint names are SMPL's)"
    if parents is None:
        raise InputError(
            f"{path}: the joint names are not SMPL's, so the skeleton needs parents (expected a "
            f"{config.parents_key!r} array or --parents; or --skeleton NAME)"
        )
    if len(parents) != J:
        raise InputError(f"{path}: {len(parents)} parents for {J} joints")
    skel = Skeleton.from_names(f"joints{J}", names, parents)
    return skel, None, f"generic skeleton {skel.name} from the file's names and parents"


def plan(src: str | Path, config: JointsConfig = JointsConfig()) -> ImportPlan:
    """Lists the source files; the skeleton and rate come from the first and must hold for all."""
    src = Path(src)
    files = _sources(src)
    root = src if src.is_dir() else src.parent
    first = read_file(files[0][1], config)
    skel, cols, how = _skeleton(first, files[0][1], config)
    fps = config.fps or first.fps
    if fps is None:
        raise InputError(f"{files[0][1]}: no frame rate (expected an 'fps' array in the file, or --fps)")
    scale = unit_scale(config.units)
    body_only = (not skel.has_hands) if config.body_only is None else config.body_only

    def reader(path: Path):
        def read() -> ClipData:
            f = read_file(path, config)
            if f.actor.shape[1] != first.actor.shape[1]:
                raise InputError(
                    f"{path}: {f.actor.shape[1]} joints, but {files[0][1].name} has {first.actor.shape[1]}"
                )
            names = config.names or f.names
            if names is not None and first.names is not None and config.names is None and f.names != first.names:
                raise InputError(f"{path}: joint names differ from those of {files[0][1].name}")
            if config.fps is None and f.fps is not None and f.fps != fps:
                raise InputError(f"{path}: fps {f.fps} differs from {fps} of {files[0][1].name}")
            a, r = (x if cols is None else x[:, cols] for x in (f.actor, f.reactor))
            a, r = (to_z_up(x.astype(np.float64) * scale, config.up).astype(np.float32) for x in (a, r))
            return ClipData(actor_w=a, reactor_w=r)

        return read

    tasks = tuple(ClipTask(name=p.stem, split=s, source=rel(p, root), read=reader(p)) for s, p in files)
    notes = [f"skeleton: {how}", f"units {config.units} -> m, up {config.up} -> z, {fps:g} fps"]
    return ImportPlan(
        format="joints", source=src, skeleton=skel, fps=float(fps), body_only=body_only, tasks=tasks,
        split_rule="split folders of the source" if any(s != "all" for s, _ in files) else "no split: 'all'",
        notes=tuple(notes), options=json.loads(json.dumps(dataclasses.asdict(config))),
    )  # fmt: skip
