"""A small synthetic tracked scene in the SIM.npz layout (docs/formats.md).

Two stick humanoids on the ``smplh22`` joints, built with ``MjSpec`` (bodies ``actor/<joint>`` and
``reactor/<joint>``, a free root and ball joints, capsules along the bones, box feet, a sphere head),
moving with smooth deterministic qpos; the reactor reaches for the actor's hand. Contacts are derived
from the poses (hand-hand where the wrists are close, feet on the ground). Tests, the USD benchmark
and first trials of ``export``/``render``/``report`` use it where no ``remos-sim track`` output exists.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from remos_sim.fileio import atomic_path
from remos_sim.skeleton import SMPLH22

# Rest offsets of each smplh22 joint from its parent [m], person facing +x, y to its left, z up.
_OFFSETS = {
    "pelvis": (0.0, 0.0, 0.0), "left_hip": (0.0, 0.09, -0.08), "right_hip": (0.0, -0.09, -0.08),
    "spine1": (0.0, 0.0, 0.11), "left_knee": (0.0, 0.0, -0.40), "right_knee": (0.0, 0.0, -0.40),
    "spine2": (0.0, 0.0, 0.13), "left_ankle": (0.0, 0.0, -0.40), "right_ankle": (0.0, 0.0, -0.40),
    "spine3": (0.0, 0.0, 0.06), "left_foot": (0.12, 0.0, -0.05), "right_foot": (0.12, 0.0, -0.05),
    "neck": (0.0, 0.0, 0.21), "left_collar": (0.0, 0.07, 0.12), "right_collar": (0.0, -0.07, 0.12),
    "head": (0.03, 0.0, 0.10), "left_shoulder": (0.0, 0.12, 0.02), "right_shoulder": (0.0, -0.12, 0.02),
    "left_elbow": (0.0, 0.26, 0.0), "right_elbow": (0.0, -0.26, 0.0), "left_wrist": (0.0, 0.25, 0.0),
    "right_wrist": (0.0, -0.25, 0.0),
}
_PELVIS_HEIGHT = 0.95  # [m]
_FOOT_HALF = (0.09, 0.045, 0.025)  # box foot half-sizes [m]


def _radius(child: str) -> float:
    for key, r in (("spine", 0.10), ("neck", 0.05), ("collar", 0.05), ("hip", 0.08), ("knee", 0.06),
                   ("ankle", 0.05), ("shoulder", 0.045), ("elbow", 0.04), ("wrist", 0.035), ("foot", 0.03),
                   ("head", 0.05)):
        if key in child:
            return r
    return 0.04


def build_scene_mjcf() -> str:
    """The MJCF XML of two ``smplh22`` stick humanoids and a ground plane."""
    import mujoco

    spec = mujoco.MjSpec()
    spec.modelname = "remos_demo_scene"
    spec.worldbody.add_geom(name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05])
    names, parents = SMPLH22.joint_names, SMPLH22.parents
    for person, x0, yaw in (("actor", 0.0, 0.0), ("reactor", 0.8, np.pi)):
        bodies = {}
        for j, name in enumerate(names):
            p = parents[j]
            if p < 0:
                q = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
                b = spec.worldbody.add_body(name=f"{person}/{name}", pos=[x0, 0, _PELVIS_HEIGHT], quat=q)
                b.add_freejoint(name=f"{person}/root")
            else:
                b = bodies[names[p]].add_body(name=f"{person}/{name}", pos=list(_OFFSETS[name]))
                b.add_joint(name=f"{person}/{name}", type=mujoco.mjtJoint.mjJNT_BALL)
            bodies[name] = b
            for c in (k for k in range(len(names)) if parents[k] == j):
                off = _OFFSETS[names[c]]
                b.add_geom(name=f"{person}/{names[c]}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                           fromto=[0, 0, 0, *off], size=[_radius(names[c]), 0, 0])
            if name == "head":
                b.add_geom(name=f"{person}/skull", type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=[0.02, 0, 0.06],
                           size=[0.10, 0, 0])
            elif name.endswith("_foot"):
                b.add_geom(name=f"{person}/{name}_sole", type=mujoco.mjtGeom.mjGEOM_BOX,
                           pos=[0.0, 0, -_FOOT_HALF[2]], size=list(_FOOT_HALF))
            elif name.endswith("_wrist"):
                side = -1 if name.startswith("right") else 1
                b.add_geom(name=f"{person}/{name}_hand", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                           fromto=[0, 0, 0, 0, side * 0.08, 0], size=[0.03, 0, 0])
    spec.compile()
    return spec.to_xml()


def _quat_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) from (3,) axes and (...,) angles [rad]."""
    axis = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    return np.concatenate([np.cos(angle / 2)[..., None], np.sin(angle / 2)[..., None] * axis], axis=-1)


def demo_qpos(model, num_frames: int, fps: float, *, phase: float = 0.0) -> np.ndarray:
    """(N, nq) smooth scene qpos: both persons sway, step and swing their arms; the reactor reaches."""
    import mujoco

    t = 0.8 + np.arange(num_frames) / fps  # from 0.8 s: the hands meet within the first second
    q = np.tile(model.qpos0, (num_frames, 1))
    for jid in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, jid)
        adr = model.jnt_qposadr[jid]
        person, _, joint = name.partition("/")
        s = 1.0 if person == "actor" else -1.0
        w = 2 * np.pi * 0.5 * t + phase + (0.0 if person == "actor" else 0.7)
        if model.jnt_type[jid] == mujoco.mjtJoint.mjJNT_FREE:
            q[:, adr] += s * 0.05 * np.sin(w)
            q[:, adr + 1] += 0.04 * np.sin(0.5 * w)
            q[:, adr + 2] += 0.015 * np.sin(2 * w)
            continue
        angle = np.zeros_like(t)
        axis = np.array([0.0, 1.0, 0.0])
        if joint.endswith("hip"):
            angle = (0.35 if "left" in joint else -0.35) * np.sin(w)
        elif joint.endswith("knee"):
            angle = 0.4 * (1 + np.sin(w + (0 if "left" in joint else np.pi)))
        elif joint.endswith("shoulder"):
            axis = np.array([-1.0, 0.0, 0.0]) if "left" in joint else np.array([1.0, 0.0, 0.0])
            angle = 1.1 + 0.3 * np.sin(w)  # arms down from the T-pose, swinging
            if (person, joint) in (("actor", "right_shoulder"), ("reactor", "left_shoulder")):
                axis = np.array([0.0, 0.0, 1.0])  # the reaching arms swing forward, towards each other
                angle = (1.0 if person == "actor" else -1.0) * (1.2 + 0.35 * np.sin(w))
        elif joint.endswith("elbow"):
            axis = np.array([0.0, 0.0, 1.0])
            angle = (0.5 if "left" in joint else -0.5) * (1 + np.sin(w))
            if (person, joint) in (("actor", "right_elbow"), ("reactor", "left_elbow")):
                angle = 0.0 * t
        elif joint.startswith("spine"):
            axis = np.array([1.0, 0.0, 0.0])
            angle = 0.05 * np.sin(w)
        q[:, adr:adr + 4] = _quat_axis_angle(axis, angle)
    return q


def _synth_contacts(model, qpos: np.ndarray) -> dict[str, np.ndarray]:
    """Contacts derived from the poses: close hands of the two persons, and feet on the ground."""
    import mujoco

    from remos_sim.export.simdata import body_poses

    xpos, _ = body_poses(model, qpos)
    bid = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in
           ("actor/right_wrist", "actor/left_wrist", "reactor/right_wrist", "reactor/left_wrist",
            "actor/left_foot", "actor/right_foot", "reactor/left_foot", "reactor/right_foot")}
    rows = []
    for i in range(qpos.shape[0]):
        for a in ("actor/right_wrist", "actor/left_wrist"):
            for r in ("reactor/right_wrist", "reactor/left_wrist"):
                pa, pr = xpos[i, bid[a]], xpos[i, bid[r]]
                gap = np.linalg.norm(pr - pa)
                if gap < 0.2:
                    n = (pr - pa) / max(gap, 1e-9)
                    depth = 0.2 - gap
                    rows.append((i, a.replace("/", ":"), r.replace("/", ":"), (pa + pr) / 2, n, depth,
                                 400.0 * depth))
        for f in ("actor/left_foot", "actor/right_foot", "reactor/left_foot", "reactor/right_foot"):
            z = xpos[i, bid[f], 2] - 2 * _FOOT_HALF[2]
            if z < 0.02:
                p = xpos[i, bid[f]].copy()
                p[2] = 0.0
                rows.append((i, f.replace("/", ":"), "ground", p, np.array([0.0, 0.0, -1.0]), max(-z, 0.0),
                             350.0 + 2e4 * max(-z, 0.0)))
    if not rows:
        raise AssertionError("the demo motion must produce contacts")
    cols = list(zip(*rows, strict=True))
    return {
        "contact_frame": np.asarray(cols[0], np.int32),
        "contact_part1": np.asarray(cols[1]),
        "contact_part2": np.asarray(cols[2]),
        "contact_pos": np.asarray(cols[3], np.float32),
        "contact_normal": np.asarray(cols[4], np.float32),
        "contact_depth": np.asarray(cols[5], np.float32),
        "contact_force": np.asarray(cols[6], np.float32),
    }


def _joint_positions(model, qpos: np.ndarray, person: str) -> np.ndarray:
    """(N, 22, 3) float32 joint positions: the person's body origins, in smplh22 order."""
    import mujoco

    from remos_sim.export.simdata import body_poses

    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{person}/{n}") for n in SMPLH22.joint_names]
    return body_poses(model, qpos)[0][:, ids].astype(np.float32)


def write_demo_sim(path: str | os.PathLike, *, num_frames: int = 20, fps: float = 30.0,
                   overwrite: bool = False, with_target: bool = True) -> Path:
    """Writes a synthetic SIM.npz of `num_frames` frames at `fps` [1/s]; returns its path.

    The kinematic target is the same motion with a phase lead, so the ghost differs from the simulation.
    """
    import mujoco

    xml = build_scene_mjcf()
    model = mujoco.MjModel.from_xml_string(xml)
    q_sim = demo_qpos(model, num_frames, fps)
    q_tgt = demo_qpos(model, num_frames, fps, phase=0.25)
    nq_a = int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "reactor/root")])
    arrays = {
        "actor": _joint_positions(model, q_tgt, "actor"),
        "reactor": _joint_positions(model, q_tgt, "reactor"),
        "fps": np.asarray(fps, np.float32),
        "joint_names": np.asarray(SMPLH22.joint_names),
        "parents": SMPLH22.parents_array,
        "skeleton": np.asarray(SMPLH22.name),
        "body_only": np.asarray(True),
        "actor_sim": _joint_positions(model, q_sim, "actor"),
        "reactor_sim": _joint_positions(model, q_sim, "reactor"),
        "actor_qpos": q_sim[:, :nq_a],
        "reactor_qpos": q_sim[:, nq_a:],
        "scene_mjcf": np.asarray(xml),
        "actor_residual_wrench": np.zeros((num_frames, 6), np.float32),
        "reactor_residual_wrench": np.zeros((num_frames, 6), np.float32),
        "sim_unstable_frame": np.asarray(-1, np.int32),
        "meta_json": np.asarray(json.dumps({"history": [
            {"verb": "sample", "checkpoint": "models/demo.safetensors", "seed": 7, "sampler": "ddim",
             "guidance": "contact"},
            {"verb": "track", "settings": {"kp": 300.0, "kd": 30.0, "substeps": 4}},
        ]})),
        **_synth_contacts(model, q_sim),
    }
    if with_target:
        arrays["actor_target_qpos"] = q_tgt[:, :nq_a]
        arrays["reactor_target_qpos"] = q_tgt[:, nq_a:]
    with atomic_path(path, overwrite=overwrite) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    return Path(path)
