"""A tracked scene as the exporters read it: SIM.npz (docs/formats.md) plus its compiled MuJoCo model.

`remos-sim track` writes the scene's MJCF, both humanoids' generalized positions per frame, the
kinematic targets and the recorded contacts. This module checks those keys once, compiles the MJCF,
tells which bodies belong to which person (body names start with ``actor/`` or ``reactor/``) and
turns qpos into world poses with ``mj_kinematics``. It reads data only: no simulation is run here.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from remos_sim.errors import InputError
from remos_sim.motion.clip import PERSONS, PairClip, load_pair

CONTACT_KEYS = ("contact_frame", "contact_part1", "contact_part2", "contact_pos", "contact_normal",
                "contact_depth", "contact_force")


@dataclasses.dataclass(frozen=True, eq=False)
class Contacts:
    """Contacts recorded during tracking, sorted by frame.

    Attributes:
      frame: (C,) int frame of each contact.
      part1, part2: (C,) ``actor:<body>``, ``reactor:<body>`` or ``ground``.
      pos_w: (C, 3) contact points, world [m].
      normal_w: (C, 3) unit normals from part1 to part2, world.
      depth: (C,) penetration depth [m] (positive: overlap).
      force: (C,) normal force [N].
      near: (C,) bool, True for a near contact (the bodies within reach, not touching: no overlap,
        no force): SIM.npz's ``contact_near`` where the file has it, else ``depth < 0``.
    """

    frame: np.ndarray
    part1: np.ndarray
    part2: np.ndarray
    pos_w: np.ndarray
    normal_w: np.ndarray
    depth: np.ndarray
    force: np.ndarray
    near: np.ndarray | None = None

    def __post_init__(self) -> None:
        near = np.asarray(self.depth) < 0 if self.near is None else np.asarray(self.near, dtype=bool)
        if near.shape != np.shape(self.frame):
            raise InputError(f"contact_near must have shape {np.shape(self.frame)} like contact_frame, "
                             f"got {near.shape}")
        object.__setattr__(self, "near", near)

    def __len__(self) -> int:
        return int(self.frame.shape[0])

    @classmethod
    def empty(cls) -> Contacts:
        z = np.zeros((0, 3), np.float32)
        return cls(np.zeros(0, np.int64), np.zeros(0, "U1"), np.zeros(0, "U1"), z, z.copy(),
                   np.zeros(0, np.float32), np.zeros(0, np.float32))

    def frame_slices(self, num_frames: int) -> np.ndarray:
        """(N + 1,) offsets: the contacts of frame i are ``[off[i], off[i + 1])``."""
        return np.searchsorted(self.frame, np.arange(num_frames + 1), side="left")

    def pair_labels(self) -> np.ndarray:
        """(C,) body-part pair of each contact as recorded (track orders actor, reactor, ground):
        ``actor:left_wrist|reactor:spine2``, the keys of STATS.json's ``contacts.pairs``."""
        return np.char.add(np.char.add(self.part1.astype(str), "|"), self.part2.astype(str))


@dataclasses.dataclass(frozen=True, eq=False)
class SimScene:
    """One tracked two-person scene.

    Attributes:
      path: the SIM.npz it was read from.
      clip: the motion file (``actor``/``reactor`` are the kinematic targets, ``*_sim`` in extras).
      model: the compiled MuJoCo model of ``scene_mjcf``.
      qpos: (N, nq) simulated scene qpos, ``concat(actor_qpos, reactor_qpos)``.
      target_qpos: (N, nq) retargeted kinematic targets, or None where the file has none.
      body_person: (nbody,) ``actor``, ``reactor`` or ``""`` (world and props) for each body.
      contacts: the recorded contacts.
      unstable_frame: first unstable frame, -1 where the run stayed stable.
      stats: STATS.json beside the file (or given), {} where there is none.
    """

    path: Path
    clip: PairClip
    model: Any
    qpos: np.ndarray
    target_qpos: np.ndarray | None
    body_person: tuple[str, ...]
    contacts: Contacts
    unstable_frame: int
    stats: dict

    @property
    def num_frames(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def fps(self) -> float:
        return self.clip.fps

    def joints_sim(self, person: str) -> np.ndarray | None:
        """(N, J, 3) simulated joint positions [m] of `person`, or None."""
        return self.clip.extras.get(f"{person}_sim")

    def joints_target(self, person: str) -> np.ndarray | None:
        """(N, J, 3) kinematic (sampled) joint positions [m] of `person`, or None."""
        return self.clip.actor if person == "actor" else self.clip.reactor


def person_of(name: str) -> str:
    """``actor`` or ``reactor`` where `name` starts with that word and a separator, else ``""``."""
    for p in PERSONS:
        if name.startswith(p) and (len(name) == len(p) or name[len(p)] in "/_:-."):
            return p
    return ""


def _array(extras: dict, key: str, path: Path, *, ndim: int, kind: str = "f") -> np.ndarray:
    if key not in extras:
        raise InputError(f"{path}: missing key {key!r}; a SIM.npz from `remos-sim track` has it")
    a = np.asarray(extras[key])
    if a.ndim != ndim or a.dtype.kind not in kind:
        raise InputError(f"{path}: {key} must be a {ndim}-d array of kind {kind!r}, got {a.shape} {a.dtype}")
    if a.dtype.kind == "f" and not np.isfinite(a).all():
        raise InputError(f"{path}: {key} holds NaN or infinite values")
    return a


def _contacts(extras: dict, path: Path) -> Contacts:
    present = [k for k in CONTACT_KEYS if k in extras]
    if not present:
        return Contacts.empty()
    if len(present) != len(CONTACT_KEYS):
        missing = sorted(set(CONTACT_KEYS) - set(present))
        raise InputError(f"{path}: contact arrays are incomplete, missing {missing}")
    frame = _array(extras, "contact_frame", path, ndim=1, kind="iu").astype(np.int64)
    p1 = _array(extras, "contact_part1", path, ndim=1, kind="US").astype(str)
    p2 = _array(extras, "contact_part2", path, ndim=1, kind="US").astype(str)
    pos = _array(extras, "contact_pos", path, ndim=2).astype(np.float32)
    nrm = _array(extras, "contact_normal", path, ndim=2).astype(np.float32)
    depth = _array(extras, "contact_depth", path, ndim=1).astype(np.float32)
    force = _array(extras, "contact_force", path, ndim=1).astype(np.float32)
    C = frame.shape[0]
    for k, a in (("contact_part1", p1), ("contact_part2", p2), ("contact_pos", pos), ("contact_normal", nrm),
                 ("contact_depth", depth), ("contact_force", force)):
        if a.shape[0] != C or (a.ndim == 2 and a.shape[1] != 3):
            want = f"({C}, 3)" if a.ndim == 2 else f"({C},)"
            raise InputError(f"{path}: {k} must have shape {want} like contact_frame, got {a.shape}")
    near = None
    if "contact_near" in extras:
        near = np.asarray(extras["contact_near"])
        if near.dtype.kind != "b" or near.shape != (C,):
            raise InputError(f"{path}: contact_near must be ({C},) booleans like contact_frame, got "
                             f"{near.shape} {near.dtype}")
    order = np.argsort(frame, kind="stable")
    return Contacts(frame[order], p1[order], p2[order], pos[order], nrm[order], depth[order], force[order],
                    None if near is None else near[order])


def read_stats(path: str | os.PathLike) -> dict:
    """A STATS.json as a dict (InputError where it is not JSON)."""
    path = Path(path)
    try:
        stats = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such stats file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: not a JSON stats file ({e})") from None
    if not isinstance(stats, dict):
        raise InputError(f"{path}: a stats file must hold a JSON object, got {type(stats).__name__}")
    return stats


def load_sim(path: str | os.PathLike, *, stats: str | os.PathLike | None = None) -> SimScene:
    """Reads a SIM.npz written by `remos-sim track` and compiles its scene.

    Args:
      path: the SIM.npz.
      stats: a STATS.json for the headline metrics; where None, ``STATS.json`` beside `path` if present.

    Raises:
      InputError: a missing key, a wrong shape, NaN values, or an MJCF MuJoCo cannot compile.
    """
    import mujoco

    path = Path(path)
    clip = load_pair(path)
    ex = dict(clip.extras)
    if "scene_mjcf" not in ex:
        raise InputError(f"{path}: missing key 'scene_mjcf'; this is a motion file, not a SIM.npz from "
                         "`remos-sim track` (run track first)")
    try:
        model = mujoco.MjModel.from_xml_string(str(ex["scene_mjcf"]))
    except ValueError as e:
        raise InputError(f"{path}: scene_mjcf is not an MJCF MuJoCo can compile ({e})") from None
    parts = [_array(ex, f"{p}_qpos", path, ndim=2).astype(np.float64) for p in PERSONS]
    N = clip.num_frames
    for p, q in zip(PERSONS, parts, strict=True):
        if q.shape[0] != N:
            raise InputError(f"{path}: {p}_qpos must have {N} frames like the motion, got {q.shape[0]}")
    qpos = np.concatenate(parts, axis=1)
    if qpos.shape[1] != model.nq:
        raise InputError(f"{path}: actor_qpos and reactor_qpos together must have the scene's nq = {model.nq} "
                         f"columns, got {parts[0].shape[1]} + {parts[1].shape[1]} = {qpos.shape[1]}")
    target = None
    if all(f"{p}_target_qpos" in ex for p in PERSONS):
        target = np.concatenate([_array(ex, f"{p}_target_qpos", path, ndim=2).astype(np.float64)
                                 for p in PERSONS], axis=1)
        if target.shape != qpos.shape:
            raise InputError(f"{path}: target qpos must have shape {qpos.shape} like the simulated qpos, "
                             f"got {target.shape}")
    roots = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.body_rootid[b])) or ""
             for b in range(model.nbody)]
    body_person = tuple(person_of(r) if b > 0 else "" for b, r in enumerate(roots))
    missing = [p for p in PERSONS if p not in body_person]
    if missing:
        raise InputError(f"{path}: scene_mjcf has no bodies named {[m + '/...' for m in missing]}; "
                         f"expected both persons' root bodies, found roots {sorted(set(roots[1:]))}")
    unstable = int(np.asarray(ex.get("sim_unstable_frame", -1)))
    if stats is None and (path.parent / "STATS.json").is_file():
        stats = path.parent / "STATS.json"
    return SimScene(path=path, clip=clip, model=model, qpos=qpos, target_qpos=target, body_person=body_person,
                    contacts=_contacts(ex, path), unstable_frame=unstable,
                    stats=read_stats(stats) if stats is not None else {})


def body_poses(model: Any, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World body poses for each frame via ``mj_kinematics``.

    Args:
      model: an ``mujoco.MjModel``.
      qpos: (N, nq) generalized positions.

    Returns:
      xpos_w: (N, nbody, 3) body origins [m]; xquat_w: (N, nbody, 4) orientations (w, x, y, z).
    """
    import mujoco

    d = mujoco.MjData(model)
    N = qpos.shape[0]
    xpos, xquat = np.empty((N, model.nbody, 3)), np.empty((N, model.nbody, 4))
    for i in range(N):
        d.qpos[:] = qpos[i]
        mujoco.mj_kinematics(model, d)
        xpos[i], xquat[i] = d.xpos, d.xquat
    return xpos, xquat


def geom_poses(model: Any, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World geom poses per frame: (N, ngeom, 3) centres [m] and (N, ngeom, 3, 3) rotation matrices."""
    import mujoco

    d = mujoco.MjData(model)
    N = qpos.shape[0]
    xpos, xmat = np.empty((N, model.ngeom, 3)), np.empty((N, model.ngeom, 3, 3))
    for i in range(N):
        d.qpos[:] = qpos[i]
        mujoco.mj_kinematics(model, d)
        xpos[i], xmat[i] = d.geom_xpos, d.geom_xmat.reshape(-1, 3, 3)
    return xpos, xmat
