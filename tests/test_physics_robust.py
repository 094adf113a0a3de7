"""Safeguards of the tracker against infeasible targets (notes physics4).

- Retargeting: a restarted frame keeps the root's unlimited hinges continuous with the previous frame
  (the same pose a whole turn away), so a spinning person's yaw target never jumps by 2 pi.
- Feed-forward joint torques are bounded by human peak torques by joint group, scaled by mass.
- The root hinges carry armature, which keeps the mass matrix regular near the Euler chain's singularity.
- A target that teleports (an impossible 0.25 m jump of the reactor) is tracked with a large, reported
  error and stays stable; with these safeguards switched off the same run blows up.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from remos_sim.physics.mjcf import (  # noqa: E402
    HumanoidConfig,
    SceneConfig,
    build_scene,
    compile_scene,
    joint_torque_limits,
    person_geometry,
    person_layout,
)
from remos_sim.physics.tracker import TrackConfig, track  # noqa: E402
from remos_sim.skeleton import SMPLH52  # noqa: E402

rt = importlib.import_module("remos_sim.physics.retarget")  # the package re-exports the function `retarget`


def test_unwrap_moves_unlimited_angles_by_whole_turns_only():
    ref = np.array([-6.0, 0.3, 10.0, 1.0])
    q = np.array([0.2, 0.3 + 2 * np.pi, -2.5, 1.0 + 2 * np.pi])
    mask = np.array([True, True, True, False])
    out = rt._unwrap(q, ref, mask)
    assert np.all(np.abs(out[mask] - ref[mask]) <= np.pi + 1e-12)
    turns = (out - q) / (2 * np.pi)
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-12)  # the same angles modulo 2 pi
    assert out[3] == q[3]  # limited hinges are left alone


def test_restarted_frames_keep_a_spinning_root_yaw_continuous():
    geom = person_geometry(SMPLH52)
    rest = geom.rest_positions + np.array([0.0, 0.0, 0.95])
    step = 0.4  # [rad per frame]: three whole turns over 48 frames
    angles = step * np.arange(48)
    c, s = np.cos(angles), np.sin(angles)
    R = np.zeros((len(angles), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    targets = np.einsum("nij,kj->nki", R, rest)
    kin = rt.PersonKinematics(geom)
    # every frame restarts from initial_qpos, whose yaw lies in [-pi, pi]
    res = rt.retarget(kin, targets, config=rt.RetargetConfig(restart_mm=1e-6))
    yaw = res.qpos[:, 3]
    np.testing.assert_allclose(np.diff(yaw), step, atol=1e-3)
    assert res.residual_mm.max() < 1.0


def test_joint_torque_limits_scale_with_mass_and_group():
    geoms = [person_geometry(SMPLH52)]
    limits = []
    for mass in (60.0, 90.0):
        _, m = compile_scene(build_scene(geoms, SceneConfig(humanoid=HumanoidConfig(mass=mass))))
        lay = person_layout(m, 0, SMPLH52)
        lim = joint_torque_limits(m, lay, SMPLH52)
        assert lim.shape == lay.joint_dofs.shape and (lim > 0).all()
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.dof_jntid[d])) for d in lay.joint_dofs]
        hip = lim[names.index("actor/left_hip_0")]
        np.testing.assert_allclose(hip, 400.0 * lay.mass / 70.0, rtol=1e-12)
        assert lim[names.index("actor/left_index1_0")] < lim[names.index("actor/left_wrist_0")] < hip
        limits.append(lim)
    np.testing.assert_allclose(limits[1] / limits[0], 1.5, rtol=1e-6)  # masses pass through the XML text


def test_root_hinges_carry_armature():
    cfg = HumanoidConfig(root_armature=0.25)
    _, m = compile_scene(build_scene([person_geometry(SMPLH52)], SceneConfig(humanoid=cfg)))
    lay = person_layout(m, 0, SMPLH52)
    np.testing.assert_allclose(m.dof_armature[lay.root_dofs[3:]], 0.25)
    np.testing.assert_allclose(m.dof_armature[lay.root_dofs[:3]], 0.0)


synth = pytest.importorskip("remos_sim.synth")

_OFF = dict(torque_limit_scale=1e6, root_feedback_limit=1e9, humanoid=HumanoidConfig(root_armature=0.0))


def _teleported(family: str, seed: int, shift: float = 0.25, frame: int = 30):
    clip = synth.generate_clip(family, seed)
    reactor = clip.reactor.copy()
    reactor[frame:, :, 0] += shift  # the reactor jumps sideways between two frames
    return clip.replace(reactor=reactor)


@pytest.mark.parametrize(("family", "seed"), [("handshake", 0), ("shadow_walk", 0)])
def test_teleporting_target_is_tracked_stably_with_a_reported_error(family, seed):
    r = track(_teleported(family, seed), TrackConfig())
    assert r.unstable_frame == -1
    assert np.isfinite(r.qpos).all()
    err = r.tracking_error_mm
    assert err[0].mean() < 20.0  # the actor is not disturbed (measured 6 / 11 mm)
    assert err[1, 30:].mean() > 20.0  # the reactor cannot jump: the error shows it (measured 42 / 52 mm)


def test_without_the_safeguards_the_teleport_blows_up():
    """The test above can fail: the pre-safeguard settings go unstable on the same input (frame 30)."""
    r = track(_teleported("shadow_walk", 0), TrackConfig(**_OFF))
    assert r.unstable_frame >= 30
