"""The MuJoCo Warp batch backend against MuJoCo C, on Warp's CPU device (real CMU pair).

Tolerances (float32 on the device against float64 in C), measured on the CPU device:
  - raw steps without contact (both humanoids lifted 1 m): 10 steps from the same qpos/qvel/ctrl/
    qfrc_applied, |dqpos| < 1e-5, |dqvel| < 2e-4 (measured 3e-7 and 1e-5);
  - raw steps standing on the ground (6-8 contacts): |dqpos| < 3e-3, |dqvel| < 0.3 (measured 1e-3 and
    0.15): MuJoCo Warp's contact forces differ from C's by about 2 % in the first step already
    (constraint force sum 2598 N against 2546 N; not solver convergence: a tighter tolerance does not
    change it), and contact impulses amplify that in velocities;
  - tracking: the batch tracker against ``TrackConfig(inverse_dynamics=False)`` on MuJoCo C (the same
    controller), 8 frames: simulated joints within 5 mm (measured 2.4 mm), same contact count within 10 %.
Note: the first run compiles MuJoCo Warp's CPU kernels (about 70 s); later runs use Warp's kernel cache.
"""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
wp = pytest.importorskip("warp")
mjw = pytest.importorskip("mujoco_warp")

from remos_sim.motion.clip import load_pair  # noqa: E402
from remos_sim.physics.mjwarp_backend import MjwarpConfig, batch_model, prepare, track_clips_mjwarp  # noqa: E402
from remos_sim.physics.simfile import sim_arrays  # noqa: E402
from remos_sim.physics.tracker import TrackConfig, track  # noqa: E402

FRAMES = 8


@pytest.fixture(scope="module")
def cmu_clips(cmu_pair, tmp_path_factory):
    """Two short clips of the CMU pair with different bodies per world (the second swaps the persons)."""
    from remos_sim.cli import main

    out = tmp_path_factory.mktemp("mjw") / "cmu.npz"
    assert main(["convert", str(cmu_pair[0]), str(cmu_pair[1]), "-o", str(out), "--fps", "20", "--quiet"]) == 0
    c = load_pair(out)
    return [c.replace(actor=c.actor[:FRAMES], reactor=c.reactor[:FRAMES]),
            c.replace(actor=c.reactor[30 : 30 + FRAMES], reactor=c.actor[30 : 30 + FRAMES])]


@pytest.mark.parametrize("lift, tol_q, tol_v", [(1.0, 1e-5, 2e-4), (0.0, 3e-3, 0.3)], ids=["free", "ground"])
def test_first_steps_match_mujoco_c(cmu_clips, lift, tol_q, tol_v):
    cfg = TrackConfig(inverse_dynamics=False)
    preps = [prepare([c.actor.astype(np.float64), c.reactor.astype(np.float64)], c.skeleton, c.fps, cfg)
             for c in cmu_clips]
    rng = np.random.default_rng(0)
    states, refs = [], []
    for p in preps:  # per world: its own model and a non-trivial state
        m = p.model
        d = mujoco.MjData(m)
        d.qpos[:] = p.q_ref[0]
        for lay in p.layouts:
            d.qpos[lay.root_dofs[2]] += lift
        d.qvel[:] = p.v_ref[0] + 0.05 * rng.standard_normal(m.nv)
        d.ctrl[:] = np.clip(p.q_ref[1][m.jnt_dofadr[m.actuator_trnid[:, 0]]], m.actuator_ctrlrange[:, 0],
                            m.actuator_ctrlrange[:, 1])
        d.qfrc_applied[:] = 5.0 * rng.standard_normal(m.nv)
        states.append((d.qpos.copy(), d.qvel.copy(), d.ctrl.copy(), d.qfrc_applied.copy()))
        mujoco.mj_forward(m, d)
        assert (d.ncon > 0) == (lift == 0.0)  # on the ground: the feet touch it
        mujoco.mj_step(m, d, nstep=10)
        refs.append((d.qpos.copy(), d.qvel.copy()))
    with wp.ScopedDevice("cpu"):
        mw = batch_model([p.model for p in preps], device="cpu")
        dw = mjw.put_data(preps[0].model, mujoco.MjData(preps[0].model), nworld=2, nconmax=128, njmax=1024)
        for name, k in (("qpos", 0), ("qvel", 1), ("ctrl", 2), ("qfrc_applied", 3)):
            getattr(dw, name).assign(np.stack([s[k] for s in states]).astype(np.float32))
        for _ in range(10):
            mjw.step(mw, dw)
        q, v = dw.qpos.numpy(), dw.qvel.numpy()
    for w, (q_c, v_c) in enumerate(refs):
        assert np.isfinite(q[w]).all()
        assert np.abs(q[w] - q_c).max() < tol_q, np.abs(q[w] - q_c).max()
        assert np.abs(v[w] - v_c).max() < tol_v, np.abs(v[w] - v_c).max()
    # the two worlds really are different bodies (their own body_pos), not one model twice
    assert np.abs(preps[0].model.body_pos - preps[1].model.body_pos).max() > 1e-3


def test_batch_tracking_matches_c_tracker(cmu_clips):
    cfg = TrackConfig(inverse_dynamics=False)
    out = track_clips_mjwarp(cmu_clips, cfg, backend=MjwarpConfig(device="cpu"))
    assert len(out) == 2
    for clip, r in zip(cmu_clips, out, strict=True):
        ref = track(clip, cfg)
        assert r.unstable_frame == ref.unstable_frame == -1
        assert r.sim_positions.shape == ref.sim_positions.shape == (2, FRAMES, clip.skeleton.num_joints, 3)
        dx = np.linalg.norm(r.sim_positions - ref.sim_positions, axis=-1)
        assert dx.max() < 5e-3, dx.max()
        assert abs(len(r.contacts) - len(ref.contacts)) <= 0.1 * len(ref.contacts) + 1
        assert len(ref.contacts) > 0
        # the residual root wrench agrees within 5 % of the body weight
        assert np.abs(r.residual_wrench - ref.residual_wrench)[..., :3].max() < 0.05 * r.mass.min() * 9.81
        keys = sim_arrays(r)  # SIM.npz keys are written by the same code as for the C tracker
        assert keys["actor_sim"].shape == (FRAMES, clip.skeleton.num_joints, 3)
        assert set(keys) == set(sim_arrays(ref))


def test_bad_device_is_input_error(cmu_clips):
    from remos_sim.errors import InputError

    with pytest.raises(InputError, match="not available"):
        track_clips_mjwarp(cmu_clips[:1], backend=MjwarpConfig(device="cuda:7"))
