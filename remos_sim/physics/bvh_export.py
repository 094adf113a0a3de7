"""BVH export of a simulated humanoid's motion: joint rotations from its ``qpos``, for Blender and co.

Each skeleton joint is a body of the humanoid (:mod:`remos_sim.physics.mjcf`) whose rest frame is
aligned with the world, so a joint's BVH rotation is its body's orientation relative to the parent
body (``R_local = R_parent^T R_body`` from ``mj_kinematics``; the root's is its world orientation),
the OFFSETs are the bodies' rest offsets (``model.body_pos``) and the root carries the pelvis'
world position.

File convention: **Y up, metres**. World (Z up) vectors map to the file by ``(x, y, z) -> (x, z, -y)``
(the inverse of the importer's Y-up rule in docs/formats.md) and rotations by ``C R C^T``. Blender's
BVH importer (defaults: forward -Z, up Y, scale 1) then puts the humanoid back in the world frame of
remos_sim exactly: Blender's Z is our Z, 1 Blender unit is 1 m. ``up="z"`` writes the world frame
unchanged instead (import it into Blender with up = Z, forward = Y). Rotation channels are
``Zrotation Yrotation Xrotation`` (intrinsic, degrees) on every joint; leaf joints get an End Site
that continues their bone, so every bone has a length in Blender.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from remos_sim.errors import InputError
from remos_sim.motion.clip import PERSONS
from remos_sim.skeleton import Skeleton

# world (Z up) -> file (Y up): (x, y, z) -> (x, z, -y)
ZUP_TO_YUP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def _axes(up: str) -> np.ndarray:
    if up == "y":
        return ZUP_TO_YUP
    if up == "z":
        return np.eye(3)
    raise InputError(f"up must be 'y' or 'z', got {up!r}")


def _end_sites(skeleton: Skeleton, offsets: np.ndarray) -> tuple[list[int], np.ndarray]:
    """End Sites of the leaf joints: half the joint's own bone further on (5 cm up where it has none)."""
    has_kids = np.zeros(skeleton.num_joints, dtype=bool)
    for p in skeleton.parents:
        if p >= 0:
            has_kids[p] = True
    leaves = [j for j in range(skeleton.num_joints) if not has_kids[j]]
    out = []
    for j in leaves:
        v = offsets[j]
        out.append(0.5 * v if np.linalg.norm(v) > 1e-4 else np.array([0.0, 0.0, 0.05]))
    return leaves, np.asarray(out, dtype=np.float64).reshape(-1, 3)


def humanoid_bvh(model, qpos: np.ndarray, *, person: int, skeleton: Skeleton, fps: float, up: str = "y",
                 scene_qpos: np.ndarray | None = None):
    """The BVH motion of one humanoid of a scene.

    Args:
      model: the compiled scene (``mujoco.MjModel``, e.g. from SIM.npz's ``scene_mjcf``).
      qpos: (N, nq_p) that person's generalized positions (SIM.npz ``actor_qpos``/``reactor_qpos``).
      person: 0 for the actor, 1 for the reactor.
      skeleton: the clip's skeleton (joint names and parents of the BVH).
      fps: frame rate [1/s].
      up: ``"y"`` (file Y up, Blender's default) or ``"z"`` (the world frame unchanged).
      scene_qpos: (nq,) the rest of the scene's qpos (the other person); zeros where None. Only this
        person's bodies are read, so it does not change the result.

    Returns:
      A :class:`~remos_sim.motion.bvh.BvhMotion` in metres whose joint positions are the simulated
      joint positions mapped by the file's axes.
    """
    import mujoco
    from scipy.spatial.transform import Rotation

    from remos_sim.motion.bvh import hierarchy_from_parents, motion_from_local
    from remos_sim.physics.mjcf import person_layout

    C = _axes(up)
    lay = person_layout(model, person, skeleton)
    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != lay.nq or len(qpos) < 1:
        raise InputError(f"qpos of the {PERSONS[person]} must have shape (N, {lay.nq}), got {qpos.shape}")
    if not np.isfinite(qpos).all():
        raise InputError(f"qpos of the {PERSONS[person]} holds NaN or infinite values")
    if not fps > 0:
        raise InputError(f"fps must be positive, got {fps}")
    d = mujoco.MjData(model)
    if scene_qpos is not None:
        d.qpos[:] = scene_qpos
    a0, a1 = lay.qpos_adr
    N, J = len(qpos), skeleton.num_joints
    xmat = np.empty((N, J, 3, 3))
    root = np.empty((N, 3))
    for n in range(N):
        d.qpos[a0:a1] = qpos[n]
        mujoco.mj_kinematics(model, d)
        xmat[n] = d.xmat[lay.body_ids].reshape(J, 3, 3)
        root[n] = d.xpos[lay.body_ids[0]]
    parents = np.asarray(skeleton.parents)
    local = xmat.copy()
    kids = np.flatnonzero(parents >= 0)
    local[:, kids] = np.swapaxes(xmat[:, parents[kids]], -1, -2) @ xmat[:, kids]  # R_parent^T R_body
    local = C @ local @ C.T
    quat_xyzw = Rotation.from_matrix(local.reshape(-1, 3, 3)).as_quat().reshape(N, J, 4)
    quat = np.concatenate([quat_xyzw[..., 3:], quat_xyzw[..., :3]], axis=-1)  # (w, x, y, z)
    offsets_w = np.asarray(model.body_pos[lay.body_ids], dtype=np.float64).copy()
    offsets_w[0] = 0.0  # the root's position is its channels
    offsets = offsets_w @ C.T
    leaves, sites = _end_sites(skeleton, offsets)
    h = hierarchy_from_parents(skeleton.joint_names, skeleton.parents, offsets, rotation_order="ZYX",
                               end_site_parents=leaves, end_site_offsets=sites)
    trans = np.repeat(offsets[None], N, axis=0)
    trans[:, 0] = root @ C.T
    return motion_from_local(h, quat, trans, frame_time=1.0 / float(fps))


def sim_bvh_paths(out_dir, num_persons: int, *, overwrite: bool = False) -> list[Path]:
    """``out_dir/actor_sim.bvh`` (and ``reactor_sim.bvh``), checked for writing.

    Raises:
      InputError: `out_dir` exists and is not a folder.
      OutputExistsError: a file exists and `overwrite` is false.
    """
    from remos_sim.fileio import check_output

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"BVH folder {out} exists and is not a folder")
    return [check_output(out / f"{PERSONS[i]}_sim.bvh", overwrite=overwrite) for i in range(num_persons)]


def write_sim_bvh(out_dir, scene_xml: str, qpos: Sequence[np.ndarray], *, skeleton: Skeleton, fps: float,
                  up: str = "y", overwrite: bool = False) -> list[Path]:
    """Writes ``actor_sim.bvh`` (and ``reactor_sim.bvh``) of a tracked scene into `out_dir`.

    Args:
      scene_xml: the scene's MJCF (SIM.npz ``scene_mjcf``, ``TrackResult.scene_xml``).
      qpos: per person (N, nq_p) generalized positions, actor first.
      up: the file's up axis, ``"y"`` (default) or ``"z"``; see the module doc.

    Every file is checked before any is written, and each is written atomically.

    Raises:
      OutputExistsError: a file exists and `overwrite` is false.
    """
    import mujoco

    from remos_sim.motion.bvh import write_bvh

    if not 1 <= len(qpos) <= 2:
        raise InputError(f"one or two persons' qpos expected, got {len(qpos)}")
    paths = sim_bvh_paths(out_dir, len(qpos), overwrite=overwrite)
    model = mujoco.MjModel.from_xml_string(scene_xml)
    motions = [humanoid_bvh(model, q, person=i, skeleton=skeleton, fps=fps, up=up) for i, q in enumerate(qpos)]
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    return [write_bvh(m, p, overwrite=overwrite) for m, p in zip(motions, paths, strict=True)]
