"""`remos-sim track` and the tracker: the real CMU pair, an unstable run, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from remos_sim.motion.clip import PairClip, load_pair, save_pair  # noqa: E402
from remos_sim.physics import mjcf  # noqa: E402
from remos_sim.physics.tracker import GRAVITY, TrackConfig, track  # noqa: E402
from remos_sim.skeleton import SMPLH22  # noqa: E402


@pytest.fixture(scope="module")
def cmu_npz(cmu_pair, tmp_path_factory):
    from remos_sim.cli import main

    out = tmp_path_factory.mktemp("cmu") / "cmu_pair.npz"
    assert main(["convert", str(cmu_pair[0]), str(cmu_pair[1]), "-o", str(out), "--fps", "20", "--quiet"]) == 0
    return out


@pytest.fixture(scope="module")
def cmu_result(cmu_npz):
    clip = load_pair(cmu_npz)
    return clip, track(clip, TrackConfig())


def test_cmu_retarget_within_2cm(cmu_result):
    clip, r = cmu_result
    for i, x in enumerate((clip.actor, clip.reactor)):
        err = np.linalg.norm(r.target_positions[i] - x, axis=-1)
        assert err.max() < 0.02, err.max()


def test_cmu_pair_tracked_with_small_residual(cmu_result):
    clip, r = cmu_result
    assert r.unstable_frame == -1
    err = r.tracking_error_mm
    assert (err < 500.0).all()  # every frame within 0.5 m
    assert err.mean(axis=1).max() < 40.0
    for i in range(2):
        F = np.linalg.norm(r.residual_wrench[i, 1:, :3], axis=-1)
        assert F.mean() < 0.15 * r.mass[i] * GRAVITY
    # the mocap hands never come closer than 0.16 m: no hand contact
    hand = [p for p in np.concatenate([r.contacts.part1, r.contacts.part2]) if "hand" in p]
    assert hand == []


def test_cmu_simulated_ground_penetration_is_mujocos_contact_depth(cmu_result):
    """The simulated measure is MuJoCo's: per frame, the deepest ground contact ``dist`` of a person's geoms
    after ``mj_forward`` at the saved qpos equals the lowest ground-geometry height, to 1e-6 m."""
    from remos_sim.physics import ground

    clip, r = cmu_result
    m = mujoco.MjModel.from_xml_string(r.scene_xml)
    d = mujoco.MjData(m)
    g0 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    lays = [mjcf.person_layout(m, i, clip.skeleton) for i in range(2)]
    heights = [ground.simulated_heights(m, i, clip.skeleton, r.qpos[i]) for i in range(2)]
    deepest = np.zeros((2, r.qpos.shape[1]))
    for n in range(r.qpos.shape[1]):
        d.qpos[:] = np.concatenate([r.qpos[0, n], r.qpos[1, n]])
        mujoco.mj_forward(m, d)
        for c in d.contact[: d.ncon]:
            if g0 in c.geom:
                other = c.geom[1] if c.geom[0] == g0 else c.geom[0]
                i = int(other in set(lays[1].geom_ids.tolist()))
                deepest[i, n] = min(deepest[i, n], c.dist)
    for i in range(2):
        np.testing.assert_allclose(np.minimum(heights[i].lowest_z, 0.0), deepest[i], atol=1e-6)
        assert deepest[i].min() < -0.002  # the check is not vacuous: the soles sink mm into the ground


def test_cmu_ground_metrics_on_the_soles(cmu_result):
    """Toes at z = 0 after `convert`: the soles, not the foot capsules, meet the ground. Measured (notes):
    kinematic penetration mean 2.5 / 4.9 mm (the capsule measure said 43 / 32 mm); the kinematic soles
    posed from joint positions agree with MuJoCo's at the retargeted qpos to 3.7 / 2.6 mm on average."""
    from remos_sim.physics import ground
    from remos_sim.physics.simfile import track_stats

    clip, r = cmu_result
    s = track_stats(r, clip.skeleton)
    m = mujoco.MjModel.from_xml_string(r.scene_xml)
    for i, who in enumerate(("actor", "reactor")):
        kin, sim = s["kinematic"][who], s["simulated"][who]
        assert kin["ground_penetration_mm"]["mean"] < 8.0 and kin["floating_mm"]["mean"] < 2.0
        assert sim["ground_penetration_mm"]["mean"] < 8.0 and sim["floating_mm"]["mean"] < 2.0
        soles = ground.scene_sole_model(m, i, clip.skeleton)
        k = ground.kinematic_heights(r.target_positions[i], clip.skeleton, soles)
        q = ground.simulated_heights(m, i, clip.skeleton, r.target_qpos[i])
        assert np.abs(k.sole_z - q.sole_z).mean() < 0.006


def test_cmu_without_residual_reports_falls(cmu_npz):
    clip = load_pair(cmu_npz)
    r = track(clip, TrackConfig(residual=False))
    assert np.abs(r.residual_wrench).max() == 0.0
    assert r.fall_frame.shape == (2,)
    err = r.tracking_error_mm
    for i in range(2):  # a reported fall is where the deviation first passes 0.5 m
        if r.fall_frame[i] >= 0:
            assert err[i, r.fall_frame[i]] > 500.0 and (err[i, : r.fall_frame[i]] <= 500.0).all()
        else:
            assert (err[i] <= 500.0).all()


def _standing_clip(tmp_path, *, reactor=True, N=12):
    g = mjcf.person_geometry(SMPLH22)
    x = g.rest_positions.copy()
    x[:, 2] -= min(x[a, 2] for a in SMPLH22.ankles) - 0.08
    a = np.repeat(x[None], N, axis=0)
    b = a @ np.diag([-1.0, -1.0, 1.0]) + np.array([0.0, -1.5, 0.0]) if reactor else None
    clip = PairClip(actor=a, reactor=b, skeleton=SMPLH22, fps=20.0, body_only=True)
    path = tmp_path / ("pair.npz" if reactor else "actor.npz")
    save_pair(clip, path)
    return path


def test_track_cli_writes_sim_and_stats(tmp_path, cli):
    src = _standing_clip(tmp_path)
    out, stats = tmp_path / "sim.npz", tmp_path / "stats.json"
    code, _, err = cli("track", src, "-o", out, "--stats", stats, "--quiet")
    assert code == 0, err
    clip = load_pair(out)
    e = clip.extras
    assert e["actor_sim"].shape == clip.actor.shape and e["reactor_sim"].shape == clip.actor.shape
    assert int(e["sim_unstable_frame"]) == -1
    # the saved MJCF rebuilds the model: kinematics at the saved qpos reproduce the simulated joints
    m = mujoco.MjModel.from_xml_string(str(e["scene_mjcf"]))
    d = mujoco.MjData(m)
    d.qpos[:] = np.concatenate([e["actor_qpos"][5], e["reactor_qpos"][5]])
    mujoco.mj_kinematics(m, d)
    lay = mjcf.person_layout(m, 1, SMPLH22)
    np.testing.assert_allclose(d.xpos[lay.body_ids], e["reactor_sim"][5], atol=1e-5)
    s = json.loads(stats.read_text())
    assert s["stability"]["stable"] and s["tracking"]["actor"]["tracked_share"] == 1.0
    assert set(s["kinematic"]) == {"actor", "reactor", "inter_person_penetration_mm"}
    assert clip.meta["history"][-1]["verb"] == "track"


def test_track_actor_only(tmp_path, cli):
    src = _standing_clip(tmp_path, reactor=False)
    code, _, err = cli("track", src, "-o", tmp_path / "sim.npz", "--quiet")
    assert code == 0, err
    e = load_pair(tmp_path / "sim.npz").extras
    assert "actor_qpos" in e and "reactor_qpos" not in e


def test_unstable_simulation_is_reported_not_raised(tmp_path, cli):
    src = _standing_clip(tmp_path)
    out, stats = tmp_path / "sim.npz", tmp_path / "stats.json"
    code, _, err = cli("track", src, "-o", out, "--stats", stats, "--timestep", "0.05", "--control-hz", "20",
                       "--kp-scale", "1000", "--damping-ratio", "0", "--quiet")
    assert code == 0, err
    s = json.loads(stats.read_text())
    assert not s["stability"]["stable"] and s["stability"]["unstable_frame"] >= 1
    e = load_pair(out).extras
    assert int(e["sim_unstable_frame"]) == s["stability"]["unstable_frame"]
    assert np.isfinite(e["actor_sim"]).all()


def test_bad_input_is_one_error_line(tmp_path, cli):
    code, _, err = cli("track", tmp_path / "missing.npz", "-o", tmp_path / "sim.npz")
    assert code == 2 and err.startswith("error:") and len(err.strip().splitlines()) == 1
    src = _standing_clip(tmp_path)
    (tmp_path / "exists.npz").write_bytes(b"x")
    code, _, err = cli("track", src, "-o", tmp_path / "exists.npz")
    assert code == 2 and "already exists" in err
    code, _, err = cli("track", src, "-o", tmp_path / "s.npz", "--all-samples")
    assert code == 2 and "reactor_samples" in err and not (tmp_path / "s.npz").exists()
    code, _, err = cli("track", src, "-o", tmp_path / "s.npz", "--timestep", "-1")
    assert code == 2 and err.startswith("error:") and not (tmp_path / "s.npz").exists()


def test_a_person_tracked_again_is_not_retargeted_again(tmp_path, monkeypatch):
    """Contact guidance and evaluation track the same actor with every sample: its retargeting is kept
    (the last few persons), and the result is the same as tracking afresh, bit for bit."""
    import remos_sim.physics.tracker as tr

    clip = load_pair(_standing_clip(tmp_path))
    calls = []
    real = tr.retarget
    monkeypatch.setattr(tr, "retarget", lambda *a, **k: calls.append(1) or real(*a, **k))
    tr._RETARGETED.clear()
    first = tr.track_arrays([clip.actor, clip.reactor], clip.skeleton, clip.fps)
    assert len(calls) == 2
    moved = clip.reactor + np.float32([0.0, 0.01, 0.0])  # a new sample with the same actor
    tr.track_arrays([clip.actor, moved], clip.skeleton, clip.fps)
    assert len(calls) == 3  # the actor's retargeting was reused
    again = tr.track_arrays([clip.actor, clip.reactor], clip.skeleton, clip.fps)
    assert len(calls) == 3
    np.testing.assert_array_equal(again.sim_positions, first.sim_positions)
    np.testing.assert_array_equal(again.residual_wrench, first.residual_wrench)
