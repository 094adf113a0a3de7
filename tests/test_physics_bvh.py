"""BVH export of the simulated humanoids: rotations from qpos reproduce the simulated joint positions."""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from remos_sim.motion.bvh import bvh_positions, read_bvh  # noqa: E402
from remos_sim.motion.clip import PairClip, load_pair, save_pair  # noqa: E402
from remos_sim.physics import mjcf  # noqa: E402
from remos_sim.physics.bvh_export import ZUP_TO_YUP, humanoid_bvh, write_sim_bvh  # noqa: E402
from remos_sim.skeleton import SMPLH22, SMPLH52  # noqa: E402


def _random_scene(skeleton, seed=0, N=6):
    """A two-person scene and per-person qpos with every hinge away from zero (within its range)."""
    rng = np.random.default_rng(seed)
    geoms = [mjcf.person_geometry(skeleton), mjcf.person_geometry(skeleton)]
    xml, m = mjcf.compile_scene(mjcf.build_scene(geoms))
    qs = []
    for i in range(2):
        lay = mjcf.person_layout(m, i, skeleton)
        a0, a1 = lay.qpos_adr
        jid = np.asarray(m.dof_jntid[a0:a1])
        lo, hi = m.jnt_range[jid, 0], m.jnt_range[jid, 1]
        lim = m.jnt_limited[jid] > 0
        q = rng.uniform(-1.0, 1.0, (N, a1 - a0))
        q = np.where(lim, lo + (hi - lo) * (0.5 + 0.4 * q), q)
        q[:, :3] = rng.normal(0, 0.5, (N, 3)) + np.array([1.5 * i, 0.0, 0.9])
        qs.append(q)
    return xml, m, qs


def _in_skeleton_order(bvh, skeleton):
    """(N, J, 3) BVH joint positions [file axes] in the skeleton's joint order."""
    order = [bvh.hierarchy.index(n) for n in skeleton.joint_names]
    return bvh_positions(bvh)[:, order]


def _sim_positions(m, q, person, skeleton):
    d = mujoco.MjData(m)
    lay = mjcf.person_layout(m, person, skeleton)
    out = []
    for row in q:
        d.qpos[lay.qpos_adr[0] : lay.qpos_adr[1]] = row
        mujoco.mj_kinematics(m, d)
        out.append(d.xpos[lay.body_ids].copy())
    return np.asarray(out)


@pytest.mark.parametrize("skeleton", [SMPLH22, SMPLH52], ids=lambda s: s.name)
@pytest.mark.parametrize("up", ["y", "z"])
def test_bvh_reads_back_to_simulated_joints(tmp_path, skeleton, up):
    xml, m, qs = _random_scene(skeleton)
    paths = write_sim_bvh(tmp_path, xml, qs, skeleton=skeleton, fps=30.0, up=up)
    assert [p.name for p in paths] == ["actor_sim.bvh", "reactor_sim.bvh"]
    C = ZUP_TO_YUP if up == "y" else np.eye(3)
    for i, p in enumerate(paths):
        bvh = read_bvh(p)
        assert sorted(bvh.hierarchy.names) == sorted(skeleton.joint_names)  # written depth-first
        assert abs(bvh.frame_time - 1 / 30) < 1e-9
        x_file = _in_skeleton_order(bvh, skeleton)
        x_world = x_file @ C  # file -> world: C^T x
        ref = _sim_positions(m, qs[i], i, skeleton)
        np.testing.assert_allclose(x_world, ref, atol=1e-4)


def test_bvh_is_y_up_in_metres(tmp_path):
    """Blender's importer takes file Y as up: the head is above the pelvis along file Y, by about 0.5 m."""
    g = mjcf.person_geometry(SMPLH22)
    xml, m = mjcf.compile_scene(mjcf.build_scene([g]))
    q = np.zeros((2, m.nq))
    q[:, 2] = 0.95
    motion = humanoid_bvh(m, q, person=0, skeleton=SMPLH22, fps=20.0)
    x = _in_skeleton_order(motion, SMPLH22)[0]
    head, pelvis = SMPLH22.index("head"), SMPLH22.index("pelvis")
    up = x[head] - x[pelvis]
    assert 0.3 < up[1] < 0.8 and abs(up[0]) < 0.05 and abs(up[2]) < 0.1
    assert abs(x[pelvis, 1] - 0.95) < 1e-9  # root height in metres along Y
    # leaf joints carry End Sites, so every bone has a length when imported
    assert motion.hierarchy.num_end_sites == sum(1 for j in range(22) if j not in SMPLH22.parents)


def test_track_cli_writes_bvh(tmp_path, cli):
    g = mjcf.person_geometry(SMPLH22)
    x = g.rest_positions.copy()
    x[:, 2] -= min(x[a, 2] for a in SMPLH22.ankles) - 0.08
    a = np.repeat(x[None], 8, axis=0)
    b = a @ np.diag([-1.0, -1.0, 1.0]) + np.array([0.0, -1.5, 0.0])
    src = tmp_path / "pair.npz"
    save_pair(PairClip(actor=a, reactor=b, skeleton=SMPLH22, fps=20.0, body_only=True), src)
    out, bdir = tmp_path / "sim.npz", tmp_path / "bvh"
    code, _, err = cli("track", src, "-o", out, "--bvh-dir", bdir, "--quiet")
    assert code == 0, err
    sim = load_pair(out).extras
    for who in ("actor", "reactor"):
        x_world = _in_skeleton_order(read_bvh(bdir / f"{who}_sim.bvh"), SMPLH22) @ ZUP_TO_YUP
        np.testing.assert_allclose(x_world, sim[f"{who}_sim"], atol=1e-4)
    # a second run does not overwrite the BVH files without --overwrite; nothing else is written
    code, _, err = cli("track", src, "-o", tmp_path / "sim2.npz", "--bvh-dir", bdir)
    assert code == 2 and err.startswith("error:") and "already exists" in err
    assert not (tmp_path / "sim2.npz").exists()
    (tmp_path / "afile").write_text("x")
    code, _, err = cli("track", src, "-o", tmp_path / "sim3.npz", "--bvh-dir", tmp_path / "afile")
    assert code == 2 and "not a folder" in err and len(err.strip().splitlines()) == 1
