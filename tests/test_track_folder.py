"""`track_to_sim` (the library form of `remos-sim track`) and the scale-out hooks of the command line:
a folder of pair files (serially or on Ray) and the MuJoCo Warp backend."""

from __future__ import annotations

import json

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from remos_sim.motion.clip import PairClip, load_pair, save_pair  # noqa: E402
from remos_sim.physics import mjcf  # noqa: E402
from remos_sim.physics.simfile import track_to_sim  # noqa: E402
from remos_sim.physics.tracker import TrackConfig, track  # noqa: E402
from remos_sim.skeleton import SMPLH22  # noqa: E402

FRAMES = 8


def _pair(scale: float = 1.0, *, samples: int = 0, seed: int = 0) -> PairClip:
    """A standing pair facing each other 1.5 m apart, the reactor swaying (and `samples` noisy variants)."""
    g = mjcf.person_geometry(SMPLH22)
    x = g.rest_positions * scale
    x[:, 2] -= min(x[a, 2] for a in SMPLH22.ankles) - 0.08 * scale
    a = np.repeat(x[None], FRAMES, axis=0)
    b = a @ np.diag([-1.0, -1.0, 1.0]) + np.array([0.0, -1.5, 0.0])
    b[:, :, 0] += 0.01 * np.sin(np.arange(FRAMES))[:, None]
    kw = {}
    if samples:
        rng = np.random.default_rng(seed)
        s = np.stack([b] + [b + 0.005 * rng.standard_normal(b.shape) for _ in range(samples - 1)])
        kw = dict(reactor_samples=s.astype(np.float32))
    return PairClip(actor=a.astype(np.float32), reactor=b.astype(np.float32), skeleton=SMPLH22, fps=20.0,
                    body_only=True, **kw)


def _same_files(a, b, *, skip: tuple[str, ...] = ()) -> None:
    with np.load(a) as fa, np.load(b) as fb:
        assert sorted(fa.files) == sorted(fb.files)
        for k in set(fa.files) - set(skip):
            np.testing.assert_array_equal(fa[k], fb[k], err_msg=k)


def test_track_to_sim_samples_on_workers_equal_the_serial_runs():
    clip = _pair(samples=3)
    serial, s1 = track_to_sim(clip, TrackConfig(), samples=True)
    forked, s2 = track_to_sim(clip, TrackConfig(), samples=True, workers=2)
    for k, v in serial.extras.items():
        np.testing.assert_array_equal(v, forked.extras[k], err_msg=k)
    s1.pop("timing"), s2.pop("timing")
    assert s1 == s2 and len(s1["samples"]) == 3
    # sample 0 (== reactor) gives the SIM keys; every sample is tracked as `track(clip, sample=s)` does
    one = track(clip, TrackConfig(), sample=2)
    np.testing.assert_array_equal(serial.extras["reactor_samples_qpos"][2], one.qpos[1])
    np.testing.assert_array_equal(serial.extras["reactor_qpos"], serial.extras["reactor_samples_qpos"][0])
    assert serial.extras["reactor_samples_sim"].shape == (3, FRAMES, SMPLH22.num_joints, 3)
    rec = serial.meta["history"][-1]
    assert rec["verb"] == "track" and rec["samples"] == 3 and rec["backend"] == "mujoco" and rec["stable"]
    np.testing.assert_array_equal(serial.reactor_samples, clip.reactor_samples)  # input keys kept


def test_track_to_sim_bad_arguments_are_input_errors():
    from remos_sim.errors import InputError

    with pytest.raises(InputError, match="reactor_samples"):
        track_to_sim(_pair(), samples=True)
    with pytest.raises(InputError, match="workers"):
        track_to_sim(_pair(), workers=0)
    with pytest.raises(InputError, match="backend"):
        track_to_sim(_pair(), backend="bullet")


@pytest.fixture()
def pair_dir(tmp_path):
    src = tmp_path / "pairs"
    src.mkdir()
    save_pair(_pair(1.0), src / "a.npz")
    save_pair(_pair(0.92), src / "b.npz")
    return src


@pytest.mark.slow
def test_folder_with_and_without_ray_gives_identical_files(pair_dir, tmp_path, cli):
    pytest.importorskip("ray")
    code, out, err = cli("track", pair_dir, "-o", tmp_path / "serial")
    assert code == 0, err
    assert f"wrote {tmp_path / 'serial' / 'a' / 'SIM.npz'}" in out and "b/SIM.npz" in out
    code, _, err = cli("track", pair_dir, "-o", tmp_path / "ray", "--ray", "--quiet")
    assert code == 0, err
    for name in ("a", "b"):
        _same_files(tmp_path / "serial" / name / "SIM.npz", tmp_path / "ray" / name / "SIM.npz")
        assert (tmp_path / "serial" / name / "STATS.json").read_text() == \
            (tmp_path / "ray" / name / "STATS.json").read_text()
        sim = load_pair(tmp_path / "ray" / name / "SIM.npz")
        assert sim.meta["history"][-1]["verb"] == "track" and "actor_qpos" in sim.extras
    # the folder run is the single-file run: same arrays as `track a.npz -o sim.npz`
    code, _, err = cli("track", pair_dir / "a.npz", "-o", tmp_path / "single.npz", "--quiet")
    assert code == 0, err
    _same_files(tmp_path / "serial" / "a" / "SIM.npz", tmp_path / "single.npz", skip=("meta_json",))
    assert load_pair(tmp_path / "serial" / "a" / "SIM.npz").meta["history"][-1]["input"] == str(pair_dir / "a.npz")


def test_a_broken_file_in_the_folder_is_one_error_line_and_no_output(pair_dir, tmp_path, cli):
    (pair_dir / "c_broken.npz").write_bytes(b"not a zip file")
    out = tmp_path / "sims"
    code, _, err = cli("track", pair_dir, "-o", out, "--quiet")
    assert code == 2 and err.startswith("error:") and len(err.strip().splitlines()) == 1, err
    assert "c_broken.npz" in err
    assert not out.exists() or not any(out.iterdir())


def test_flags_that_do_not_fit_the_input_are_one_error_line(pair_dir, tmp_path, cli):
    cases = [
        (pair_dir, "--stats", tmp_path / "s.json"),  # a folder writes one stats file per input
        (pair_dir, "--all-samples"),
        (pair_dir / "a.npz", "--ray"),  # --ray needs a folder
        (pair_dir, "--address", "auto"),  # --address needs --ray
        (pair_dir / "a.npz", "--device", "cpu"),  # --device needs --backend mjwarp
        (pair_dir / "a.npz", "--workers", "0"),
    ]
    for case in cases:
        code, _, err = cli("track", case[0], "-o", tmp_path / "out.npz", *case[1:])
        assert code == 2 and err.startswith("error:") and len(err.strip().splitlines()) == 1, (case, err)
        assert not (tmp_path / "out.npz").exists()


def test_mjwarp_backend_writes_a_sim_file(pair_dir, tmp_path, cli):
    pytest.importorskip("mujoco_warp")
    out, stats = tmp_path / "sim.npz", tmp_path / "stats.json"
    code, printed, err = cli("track", pair_dir / "a.npz", "-o", out, "--stats", stats, "--backend", "mjwarp",
                             "--device", "cpu", "--quiet")
    assert code == 0, err
    assert printed.strip() == ""  # --quiet: no Warp module-load lines either
    sim = load_pair(out)
    assert sim.extras["actor_sim"].shape == sim.actor.shape and int(sim.extras["sim_unstable_frame"]) == -1
    assert sim.meta["history"][-1]["backend"] == "mjwarp"
    s = json.loads(stats.read_text())
    assert s["tracking"]["reactor"]["tracking_error_mm"]["mean"] < 30.0  # a standing pair is easy to track
