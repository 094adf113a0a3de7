"""Ray fan-out equals the serial path: evaluation of a few clips and tracking of a folder (real CMU pair).

Ray runs locally with 2 CPUs and no dashboard, started once for the module and shut down after it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from remos_sim.distributed import ray_jobs  # noqa: E402
from remos_sim.errors import InputError  # noqa: E402
from remos_sim.motion.clip import load_pair, save_pair  # noqa: E402

FRAMES = 8


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray_jobs.RayConfig()
    ray.shutdown()


@pytest.fixture(scope="module")
def clip_dir(cmu_pair, tmp_path_factory):
    """Three short CMU clips (reference files) and noisy 'generated' reactors of them (2 samples each)."""
    from remos_sim.cli import main

    root = tmp_path_factory.mktemp("ray")
    full = root / "full.npz"
    assert main(["convert", str(cmu_pair[0]), str(cmu_pair[1]), "-o", str(full), "--fps", "20", "--quiet"]) == 0
    c = load_pair(full)
    ref, gen = root / "ref", root / "gen"
    ref.mkdir()
    gen.mkdir()
    rng = np.random.default_rng(0)
    for i, start in enumerate((0, 20, 40)):
        clip = c.replace(actor=c.actor[start : start + FRAMES], reactor=c.reactor[start : start + FRAMES])
        save_pair(clip, ref / f"clip{i}.npz")
        samples = (clip.reactor[None] + 0.02 * rng.standard_normal((2, *clip.reactor.shape))).astype(np.float32)
        save_pair(clip.replace(reactor=samples[0], reactor_samples=samples), gen / f"clip{i}.npz")
    return ref, gen


def test_ray_evaluation_equals_serial(local_ray, clip_dir):
    ref, gen = clip_dir
    items = [(gen / f"clip{i}.npz", ref / f"clip{i}.npz") for i in (2, 0, 1)]  # any order in
    serial = ray_jobs.evaluate_files(items)
    fanned = ray_jobs.evaluate_files(items, ray=local_ray)
    assert fanned == serial  # same numbers, bit for bit, gathered by name
    assert list(fanned["clips"]) == ["clip0", "clip1", "clip2"]
    m = fanned["clips"]["clip0"]
    assert 10.0 < m["mpjpe_mm"] < 60.0  # 2 cm of noise per coordinate: about 32 mm per joint
    assert m["mpjpe_best_mm"] <= m["mpjpe_mm"]
    assert fanned["mean"]["mpjpe_mm"] == pytest.approx(np.mean([fanned["clips"][n]["mpjpe_mm"] for n in
                                                                fanned["clips"]]), rel=1e-12)


def test_ray_tracking_equals_serial(local_ray, clip_dir, tmp_path):
    ref, _ = clip_dir
    outs = []
    for name, cfg in (("serial", None), ("ray", local_ray)):
        jobs = ray_jobs.track_jobs(ref, tmp_path / name)
        ray_jobs.track_folder(jobs, ray=cfg)
        outs.append(tmp_path / name)
    for i in range(3):
        a = np.load(outs[0] / f"clip{i}" / "SIM.npz")
        b = np.load(outs[1] / f"clip{i}" / "SIM.npz")
        assert set(a.files) == set(b.files)
        for k in a.files:
            if k == "meta_json":
                continue
            assert np.array_equal(a[k], b[k]), k
        sa = json.loads((outs[0] / f"clip{i}" / "STATS.json").read_text())
        sb = json.loads((outs[1] / f"clip{i}" / "STATS.json").read_text())
        assert sa == sb
        assert "actor_sim" in a.files and a["actor_sim"].shape == (FRAMES, 22, 3)


def test_ray_task_bad_input_is_input_error(local_ray, tmp_path):
    bad = tmp_path / "in"
    bad.mkdir()
    (bad / "broken.npz").write_bytes(b"not a zip")
    jobs = ray_jobs.track_jobs(bad, tmp_path / "out")
    with pytest.raises(InputError):
        ray_jobs.track_folder(jobs, ray=local_ray)
    assert not (tmp_path / "out" / "broken.npz").exists()


def test_track_jobs_checks_before_work(tmp_path, clip_dir):
    ref, _ = clip_dir
    with pytest.raises(InputError, match="found none"):
        ray_jobs.track_jobs(tmp_path, tmp_path / "out")
    out = tmp_path / "out2"
    (out / "clip1").mkdir(parents=True)
    (out / "clip1" / "SIM.npz").write_bytes(b"x")
    from remos_sim.errors import OutputExistsError

    with pytest.raises(OutputExistsError):
        ray_jobs.track_jobs(ref, out)
