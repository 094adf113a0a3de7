"""What touches the ground: the humanoid's box soles and the body capsules that collide with the floor.

The MJCF humanoid (:mod:`remos_sim.physics.mjcf`) stands on a box sole under each ankle. The foot
capsule (which reaches 25 % behind the ankle and past the toe) and the shin capsule (which ends at the
ankle) do not collide with the ground; every other body capsule does. This module holds that rule
and the sole boxes, so that the builder, the kinematic plausibility measures and the simulated ones
all use one geometry:

- :func:`sole_model` gives the soles of a :class:`~remos_sim.physics.mjcf.BodyGeometry` (its ankle
  heights above the sole and its toe pitch, which ``person_geometry`` estimates from the clip's
  stance frames); ``add_person`` builds the MJCF soles from it, :func:`scene_sole_model` reads them
  back from a compiled scene.
- :func:`kinematic_heights` poses the soles on joint positions (the ankle body's rotation from the
  ankle->toe direction, with no roll about it; exact for a flat foot) and adds the ground-colliding
  capsules of :func:`~remos_sim.capsules.body_capsules`.
- :func:`simulated_heights` reads the same from the simulated geom poses (``mj_kinematics`` on qpos):
  exactly the geometry MuJoCo collides with the ground, so its penetration is MuJoCo's contact ``dist``.

Heights are world z [m] of the lowest point (ground at z = 0).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from remos_sim.capsules import body_capsules
from remos_sim.errors import InputError, SimulationError
from remos_sim.skeleton import Skeleton

if TYPE_CHECKING:
    from remos_sim.physics.mjcf import BodyGeometry, HumanoidConfig

SOLE_HEEL = 0.06  # [m] the sole reaches this far behind the ankle
SOLE_TOE = 0.05  # [m] ... and this far past the toe joint
DEFAULT_FOOT = (0.0, -0.12, 0.0)  # [m] toe direction (rest frame) where a skeleton has no toe bone
_Z = np.array([0.0, 0.0, 1.0])


def ground_capsules(skeleton: Skeleton) -> np.ndarray:
    """(C,) bool: which capsules of ``body_capsules(skeleton)`` collide with the ground in the MJCF.

    All but the foot capsules (part ``foot``) and the shin capsules (the bone ending at an ankle): the
    feet touch the ground through their box soles.
    """
    caps = body_capsules(skeleton)
    ankles = set(int(a) for a in skeleton.ankles)
    return np.array([p != "foot" and int(b) not in ankles for p, b in zip(caps.part, caps.b, strict=True)])


@dataclasses.dataclass(frozen=True, eq=False)
class SoleModel:
    """The two box soles of one person, each fixed in its ankle's body frame (left first).

    In the rest pose every body frame is aligned with the world (Z up), so ``toe_rest`` is also the
    rest direction of the foot, and a foot posed with its rest ankle->toe direction has a flat sole.

    Attributes:
      ankles, toes: (2,) joint indices.
      toe_rest: (2, 3) rest offset of the toe joint from the ankle [m] (zero where the skeleton has none).
      center: (2, 3) box centre in the ankle body frame [m].
      yaw: (2,) box rotation about the body z axis [rad].
      half: (2, 3) box half sizes (length, width, thickness) [m].
    """

    ankles: np.ndarray
    toes: np.ndarray
    toe_rest: np.ndarray
    center: np.ndarray
    yaw: np.ndarray
    half: np.ndarray

    @property
    def quat(self) -> np.ndarray:
        """(2, 4) box orientation in the ankle body frame, (w, x, y, z)."""
        return np.stack([np.cos(self.yaw / 2), 0 * self.yaw, 0 * self.yaw, np.sin(self.yaw / 2)], axis=-1)

    @property
    def corners(self) -> np.ndarray:
        """(2, 8, 3) box corners in the ankle body frame [m]."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        rz = np.zeros((2, 3, 3))
        rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1.0
        local = signs[None] * self.half[:, None]  # (2, 8, 3)
        return self.center[:, None] + np.einsum("sij,skj->ski", rz, local)


def sole_model(geom: BodyGeometry, config: HumanoidConfig | None = None) -> SoleModel:
    """The soles the MJCF builder puts under `geom`'s ankles (``config``: sole width and thickness).

    Each sole is a box from ``SOLE_HEEL`` behind the ankle to ``SOLE_TOE`` past the toe (along the
    toe's horizontal direction), its bottom ``geom.ankle_height`` below the ankle.
    """
    from remos_sim.physics.mjcf import HumanoidConfig

    config = config or HumanoidConfig()
    sk = geom.skeleton
    ankles = np.asarray(sk.ankles, dtype=np.int64)
    toes = np.asarray(sk.toes, dtype=np.int64)
    toe_rest, center, yaw, half = (np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2), np.zeros((2, 3)))
    for side in range(2):
        a, t = int(ankles[side]), int(toes[side])
        rest = geom.offsets[t].astype(np.float64) if t != a else np.asarray(DEFAULT_FOOT)
        toe_rest[side] = rest if t != a else 0.0
        fwd = rest.copy()
        fwd[2] = 0.0
        length = float(np.linalg.norm(fwd))
        fwd = fwd / length if length > 1e-9 else np.asarray(DEFAULT_FOOT) / np.linalg.norm(DEFAULT_FOOT)
        length = max(length, 0.05)
        heel, tip = -SOLE_HEEL, length + SOLE_TOE
        h = float(geom.ankle_height[side])
        center[side] = fwd * (heel + tip) / 2 + np.array([0.0, 0.0, -h + config.sole_thickness / 2])
        yaw[side] = np.arctan2(fwd[1], fwd[0])
        half[side] = ((tip - heel) / 2, config.sole_width / 2, config.sole_thickness / 2)
    return SoleModel(ankles, toes, toe_rest, center, yaw, half)


def _flat_frame(f: np.ndarray) -> np.ndarray:
    """(..., 3, 3) columns (f, lateral, up') for unit foot directions f (..., 3): the lateral axis is
    horizontal (no roll about f); a vertical f takes the world x axis as lateral."""
    lat = np.cross(_Z, f)
    n = np.linalg.norm(lat, axis=-1, keepdims=True)
    lat = np.where(n > 1e-9, lat / np.maximum(n, 1e-12), np.array([1.0, 0.0, 0.0]))
    up = np.cross(f, lat)
    return np.stack([f, lat, up], axis=-1)


def foot_rotations(positions: np.ndarray, soles: SoleModel) -> np.ndarray:
    """(N, 2, 3, 3) world rotation of each ankle body estimated from joint positions (N, J, 3) [m].

    The rotation takes the rest ankle->toe direction to the posed one and keeps the foot's lateral
    axis horizontal (joint positions say nothing about the roll about the foot); identity where the
    skeleton has no toe bone.
    """
    x = np.asarray(positions, dtype=np.float64)
    out = np.broadcast_to(np.eye(3), (x.shape[0], 2, 3, 3)).copy()
    for side in range(2):
        rest = soles.toe_rest[side]
        if np.linalg.norm(rest) < 1e-9:
            continue
        d = x[:, soles.toes[side]] - x[:, soles.ankles[side]]
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        f = np.where(n > 1e-9, d / np.maximum(n, 1e-12), rest / np.linalg.norm(rest))
        F = _flat_frame(f)
        F0 = _flat_frame(rest / np.linalg.norm(rest))
        out[:, side] = F @ F0.T
    return out


def sole_corners_w(positions: np.ndarray, soles: SoleModel) -> np.ndarray:
    """(N, 2, 8, 3) world positions [m] of the sole corners posed on joint positions (N, J, 3) [m]."""
    x = np.asarray(positions, dtype=np.float64)
    R = foot_rotations(x, soles)
    ankle_w = x[:, soles.ankles]  # (N, 2, 3)
    return ankle_w[:, :, None] + np.einsum("nsij,skj->nski", R, soles.corners)


@dataclasses.dataclass(frozen=True)
class GroundHeights:
    """Per frame, the lowest points of the geometry that collides with the ground.

    Attributes:
      lowest_z: (N,) lowest point of all ground-colliding geometry [m].
      sole_z: (N, 2) lowest point of each sole (left, right) [m].
    """

    lowest_z: np.ndarray
    sole_z: np.ndarray


def kinematic_heights(positions: np.ndarray, skeleton: Skeleton, soles: SoleModel | None = None, *,
                      config: HumanoidConfig | None = None) -> GroundHeights:
    """Ground heights of joint positions (N, J, 3) [m] on the humanoid's ground geometry.

    Args:
      soles: the person's soles; None: those of ``person_geometry(skeleton, positions)``, i.e. of the
        humanoid ``track`` builds for this clip. Its ankle height comes from the clip's own stance
        frames, so an offset of the whole clip is absorbed into it; to measure a clip against a
        given person (e.g. a generated motion against its source), pass that person's soles.
      config: sole width and thickness where `soles` is None.
    """
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim != 3 or x.shape[1:] != (skeleton.num_joints, 3):
        raise InputError(f"positions must have shape (N, {skeleton.num_joints}, 3), got {x.shape}")
    if soles is None:
        from remos_sim.physics.mjcf import person_geometry

        soles = sole_model(person_geometry(skeleton, x, config=config), config)
    sole_z = sole_corners_w(x, soles)[..., 2].min(axis=-1)  # (N, 2)
    caps = body_capsules(skeleton)
    sel = ground_capsules(skeleton)
    p0, p1 = caps.segments(x)
    cap_z = np.minimum(p0[..., 2], p1[..., 2])[:, sel] - caps.radius[sel]
    lowest = np.minimum(sole_z.min(axis=-1), cap_z.min(axis=-1, initial=np.inf))
    return GroundHeights(lowest_z=lowest, sole_z=sole_z)


def _ground_geoms(model, person: int, skeleton: Skeleton):
    """(person layout, ground-colliding geom ids, sole geom id per side) of a compiled scene."""
    import mujoco

    from remos_sim.physics.mjcf import person_layout

    lay = person_layout(model, person, skeleton)
    ground = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    if ground < 0:
        raise SimulationError("the scene has no geom named 'ground'")
    ct, ca = model.geom_contype, model.geom_conaffinity
    geoms = [int(g) for g in lay.geom_ids if (ct[g] & ca[ground]) or (ct[ground] & ca[g])]
    soles = []
    for side in range(2):
        body = lay.body_ids[skeleton.ankles[side]]
        found = [g for g in geoms if model.geom_bodyid[g] == body
                 and (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "").endswith("_sole")]
        if not found:
            raise SimulationError(f"the {lay.prefix[:-1]} humanoid has no sole under joint "
                                  f"{skeleton.joint_names[skeleton.ankles[side]]!r}")
        soles.append(found[0])
    return lay, np.asarray(geoms, dtype=np.int64), soles


def scene_sole_model(model, person: int, skeleton: Skeleton) -> SoleModel:
    """The soles of person `person` (0 actor, 1 reactor) as built into a compiled scene (``MjModel``)."""
    import mujoco

    lay, _, sole_ids = _ground_geoms(model, person, skeleton)
    ankles = np.asarray(skeleton.ankles, dtype=np.int64)
    toes = np.asarray(skeleton.toes, dtype=np.int64)
    toe_rest, center, yaw, half = (np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2), np.zeros((2, 3)))
    for side, g in enumerate(sole_ids):
        if toes[side] != ankles[side]:
            toe_rest[side] = model.body_pos[lay.body_ids[toes[side]]]
        center[side] = model.geom_pos[g]
        q = model.geom_quat[g]
        if abs(q[1]) > 1e-6 or abs(q[2]) > 1e-6:
            raise SimulationError(f"sole {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)!r} is tilted in its "
                                  f"body frame (quat {q.tolist()}); expected a rotation about z only")
        yaw[side] = 2.0 * np.arctan2(q[3], q[0])
        half[side] = model.geom_size[g]
    return SoleModel(ankles, toes, toe_rest, center, yaw, half)


def _lowest_z(model, geoms: np.ndarray, xpos: np.ndarray, xmat: np.ndarray) -> np.ndarray:
    """(G,) lowest world z [m] of geoms at poses xpos (G, 3), xmat (G, 9)."""
    import mujoco

    T = mujoco.mjtGeom
    types = model.geom_type[geoms]
    size = model.geom_size[geoms]
    rz = np.abs(xmat[:, 6:9])  # |third row of R|: the world-z extent per unit of each local axis
    z = xpos[:, 2].copy()
    out = np.full(len(geoms), np.nan)
    sel = types == T.mjGEOM_SPHERE
    out[sel] = z[sel] - size[sel, 0]
    sel = types == T.mjGEOM_CAPSULE
    out[sel] = z[sel] - rz[sel, 2] * size[sel, 1] - size[sel, 0]
    sel = types == T.mjGEOM_BOX
    out[sel] = z[sel] - (rz[sel] * size[sel]).sum(axis=-1)
    sel = types == T.mjGEOM_CYLINDER
    out[sel] = z[sel] - rz[sel, 2] * size[sel, 1] - size[sel, 0] * np.sqrt(np.maximum(0.0, 1.0 - rz[sel, 2] ** 2))
    sel = types == T.mjGEOM_ELLIPSOID
    out[sel] = z[sel] - np.linalg.norm(rz[sel] * size[sel], axis=-1)
    if np.isnan(out).any():
        bad = sorted({int(t) for t in types[np.isnan(out)]})
        raise SimulationError(f"ground heights support sphere, capsule, box, cylinder and ellipsoid geoms; "
                              f"found geom type(s) {bad}")
    return out


def simulated_heights(model, person: int, skeleton: Skeleton, qpos: np.ndarray) -> GroundHeights:
    """Ground heights of a simulated humanoid from its geom poses.

    Args:
      model: the compiled scene (``MjModel``, e.g. from SIM.npz's ``scene_mjcf``).
      person: 0 for the actor, 1 for the reactor.
      qpos: (N, nq_p) the person's generalized positions (``actor_qpos`` / ``reactor_qpos``).

    Every geom of the person whose contype/conaffinity meets the ground plane's counts: the soles and
    the ground-colliding capsules. A negative height is exactly the depth MuJoCo's collision reports
    (``mjContact.dist``) for that geom against the ground.
    """
    import mujoco

    lay, geoms, sole_ids = _ground_geoms(model, person, skeleton)
    q = np.asarray(qpos, dtype=np.float64)
    a0, a1 = lay.qpos_adr
    if q.ndim != 2 or q.shape[1] != a1 - a0:
        raise InputError(f"qpos of {lay.prefix[:-1]} must have shape (N, {a1 - a0}), got {q.shape}")
    d = mujoco.MjData(model)
    where = [int(np.flatnonzero(geoms == g)[0]) for g in sole_ids]
    lowest = np.zeros(len(q))
    sole_z = np.zeros((len(q), 2))
    for n in range(len(q)):
        d.qpos[a0:a1] = q[n]
        mujoco.mj_kinematics(model, d)
        z = _lowest_z(model, geoms, d.geom_xpos[geoms], d.geom_xmat[geoms])
        lowest[n] = z.min()
        sole_z[n] = z[where]
    return GroundHeights(lowest_z=lowest, sole_z=sole_z)
