"""Ground metrics on the geometry that meets the ground in the simulation: box soles + ground capsules.

References: the compiled MJCF (the soles the builder made), MuJoCo's geom poses (``mj_kinematics``) and
MuJoCo's own collision (``mjContact.dist``), and an independent rotation for a pitched foot.
"""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from remos_sim.capsules import body_capsules  # noqa: E402
from remos_sim.physics import ground, mjcf  # noqa: E402
from remos_sim.physics import plausibility as pl  # noqa: E402
from remos_sim.skeleton import SMPLH22, SMPLH52  # noqa: E402


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _flat_clip(skeleton, N=8):
    """(N, J, 3) the canonical pose with both ankles 8 cm up (the default sole: flat on z = 0), turning
    0.3 rad and walking 2 cm per frame: the feet stay flat on the ground in every frame."""
    g = mjcf.person_geometry(skeleton)
    x = g.rest_positions.copy()
    x[:, 2] += 0.08 - x[list(skeleton.ankles), 2][:, None].mean()
    x[list(skeleton.ankles), 2] = 0.08  # both ankles exactly 8 cm up (the toes keep their offsets)
    for side in range(2):
        a, t = skeleton.ankles[side], skeleton.toes[side]
        x[t] = x[a] + g.offsets[t]
    return np.stack([x @ _rz(0.3 * n).T + np.array([0.02 * n, 0.0, 0.0]) for n in range(N)])


@pytest.mark.parametrize("skeleton", [SMPLH22, SMPLH52])
def test_flat_feet_measure_zero_and_an_offset_measures_its_size(skeleton):
    x = _flat_clip(skeleton)
    soles = ground.sole_model(mjcf.person_geometry(skeleton, x))
    np.testing.assert_allclose(soles.center[:, 2] - soles.half[:, 2], -0.08, atol=1e-9)  # bottom 8 cm below
    h = ground.kinematic_heights(x, skeleton, soles)
    np.testing.assert_allclose(h.sole_z, 0.0, atol=1e-9)
    assert pl.ground_penetration_mm(x, skeleton).max() < 1e-6  # soles estimated from the clip: the same
    assert pl.floating_mm(x, skeleton).max() == 0.0
    down = x - np.array([0.0, 0.0, 0.02])
    np.testing.assert_allclose(pl.ground_penetration_mm(down, skeleton, soles=soles), 20.0, atol=1e-6)
    assert pl.floating_mm(down, skeleton, soles=soles).max() == 0.0
    up = x + np.array([0.0, 0.0, 0.03])
    np.testing.assert_allclose(pl.floating_mm(up, skeleton, soles=soles), 25.0, atol=1e-6)  # 30 mm - 5 mm
    assert pl.ground_penetration_mm(up, skeleton, soles=soles).max() == 0.0
    # the old measure (lowest point of all capsules) saw the foot capsule here, not the sole
    assert np.abs(pl.capsule_lowest(x, skeleton).min(axis=-1)).min() > 0.005


def test_a_pitched_foot_lowers_its_sole_corner_as_the_rotated_box():
    x = _flat_clip(SMPLH22, N=1)
    soles = ground.sole_model(mjcf.person_geometry(SMPLH22, x))
    a, t = SMPLH22.ankles[0], SMPLH22.toes[0]
    theta = 0.4  # toe down about the foot's horizontal lateral axis through the ankle
    d = x[0, t] - x[0, a]
    lat = np.cross([0.0, 0.0, 1.0], d)
    lat /= np.linalg.norm(lat)
    K = np.array([[0, -lat[2], lat[1]], [lat[2], 0, -lat[0]], [-lat[1], lat[0], 0]])
    R = np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K  # Rodrigues
    pitched = x.copy()
    pitched[0, t] = x[0, a] + R @ d
    # reference: the flat sole's world corners, rotated rigidly about the ankle
    flat_w = ground.sole_corners_w(x, soles)[0, 0]
    expect = (x[0, a] + (flat_w - x[0, a]) @ R.T)[:, 2].min()
    got = ground.kinematic_heights(pitched, SMPLH22, soles).sole_z[0, 0]
    assert got == pytest.approx(expect, abs=1e-9)
    assert got < -0.02  # the toe end digs in


def _scene(skeleton, x):
    g = mjcf.person_geometry(skeleton, x)
    _, m = mjcf.compile_scene(mjcf.build_scene([g, g]))
    return g, m


def test_the_mjcf_soles_and_ground_geoms_are_the_sole_model():
    x = _flat_clip(SMPLH52)
    g, m = _scene(SMPLH52, x)
    for person in range(2):
        built = ground.scene_sole_model(m, person, SMPLH52)
        want = ground.sole_model(g)
        for field in ("toe_rest", "center", "yaw", "half"):
            np.testing.assert_allclose(getattr(built, field), getattr(want, field), atol=2e-6)  # XML digits
        lay, geoms, _ = ground._ground_geoms(m, person, SMPLH52)
        names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, int(i))[len(lay.prefix):] for i in geoms}
        caps = body_capsules(SMPLH52)
        want_names = {n for n, on in zip(caps.names, ground.ground_capsules(SMPLH52), strict=True) if on}
        assert names == want_names | {"left_foot_sole", "right_foot_sole"}
        assert not any(n.endswith("_ankle") or n in ("left_foot", "right_foot") for n in names - want_names)


def test_kinematic_heights_equal_mujocos_geom_poses_for_a_turning_flat_pose():
    """Rigid yaw and translation of the rest pose: the no-roll foot frame is exact, so the kinematic
    sole and capsule heights equal those of MuJoCo's posed geoms."""
    x = _flat_clip(SMPLH52, N=1)
    g, m = _scene(SMPLH52, x)
    lay = mjcf.person_layout(m, 0, SMPLH52)
    d = mujoco.MjData(m)
    qpos, joints = [], []
    for n, (yaw, dz) in enumerate(((0.0, 0.0), (0.7, -0.013), (-2.0, 0.021))):
        q = np.zeros(lay.nq)
        q[:3] = (0.1 * n, -0.2 * n, dz)
        q[3] = yaw  # root_yaw, about the world z axis
        d.qpos[:] = 0.0
        d.qpos[lay.qpos_adr[0]:lay.qpos_adr[1]] = q
        mujoco.mj_kinematics(m, d)
        qpos.append(q)
        joints.append(d.xpos[lay.body_ids].copy())
    sim = ground.simulated_heights(m, 0, SMPLH52, np.array(qpos))
    kin = ground.kinematic_heights(np.array(joints), SMPLH52, ground.scene_sole_model(m, 0, SMPLH52))
    np.testing.assert_allclose(kin.sole_z, sim.sole_z, atol=1e-6)
    np.testing.assert_allclose(kin.lowest_z, sim.lowest_z, atol=1e-6)
    np.testing.assert_allclose(sim.sole_z[:, 0] - sim.sole_z[0, 0], [0.0, -0.013, 0.021], atol=1e-6)


def test_bad_positions_shape_is_an_input_error():
    from remos_sim.errors import InputError

    with pytest.raises(InputError, match=r"\(N, 22, 3\)"):
        ground.kinematic_heights(np.zeros((4, 21, 3)), SMPLH22)
