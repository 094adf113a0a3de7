"""Training options of issue 20: a cosine LR schedule that decays within the run, swap augmentation off,
the actor's context in every batch, the new model options through the trainer and the command line, and
the GPU path (bench/train_gpu.sh) run here on the CPU for a few steps."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from test_train_helpers import make_dataset

from remos_sim.errors import InputError
from remos_sim.motion.dataset import load_split
from remos_sim.motion.normalize import normalize
from remos_sim.nn import load_model
from remos_sim.nn.context import context_frames, context_in_window
from remos_sim.train.data import WindowData
from remos_sim.train.trainer import TrainConfig, train

TINY = dict(d_model=16, layers=1, heads=2, batch_size=4, window=10, stride=10, val_windows=4)
NEW = dict(conditioning="adaln", positions="rope", context=8, context_stride=4)
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("tiny") / "data", train=3, val=1, test=1, frames=30)


def _log(run: Path) -> list[dict]:
    return [json.loads(ln) for ln in (run / "log.jsonl").read_text().splitlines()]


def test_the_cosine_schedule_decays_within_max_steps(data_dir, tmp_path):
    cfg = TrainConfig(**TINY, max_steps=8, lr=1e-3, lr_schedule="cosine", warmup_steps=2, checkpoint_every=100)
    train(cfg, data_dir, tmp_path / "run")
    lrs = [r["lr"] for r in _log(tmp_path / "run")]  # the LR after each step, for the next one
    ref = [1e-3 * cfg.lr_factor(s) for s in range(1, 9)]
    np.testing.assert_allclose(lrs, ref, rtol=1e-12)
    assert lrs[-1] == pytest.approx(1e-4)  # lr_min_ratio 0.1, reached at max_steps
    assert all(np.diff(lrs[1:]) < 0)  # decays after the warm-up
    # the formula: warm-up, half a cosine, the floor
    assert cfg.lr_factor(0) == 0.5 and cfg.lr_factor(1) == 1.0
    assert cfg.lr_factor(5) == pytest.approx(0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * 3 / 6)))
    assert cfg.lr_factor(100) == pytest.approx(0.1)


def test_the_step_schedule_of_the_paper_is_unchanged_and_cosine_needs_max_steps(data_dir, tmp_path):
    cfg = TrainConfig(**TINY, max_steps=3, lr_step_epochs=1.0, lr_gamma=0.5, checkpoint_every=100)
    train(cfg, data_dir, tmp_path / "step")
    spe = WindowData(load_split(data_dir, "train"), window=10, stride=10).steps_per_epoch(4)
    lrs = [r["lr"] for r in _log(tmp_path / "step")]
    assert lrs == [1e-3 * 0.5 ** ((s + 1) // spe) for s in range(3)]
    with pytest.raises(InputError, match="max_steps"):
        TrainConfig(**TINY, time_limit=60.0, lr_schedule="cosine")
    with pytest.raises(InputError, match="lr_schedule"):
        TrainConfig(**TINY, max_steps=1, lr_schedule="linear")
    with pytest.raises(InputError, match="context"):
        TrainConfig(**TINY, max_steps=1, context=2, context_stride=4)


def test_a_cosine_run_with_the_new_options_resumes_exactly(data_dir, tmp_path):
    cfg = TrainConfig(**TINY, **NEW, max_steps=4, checkpoint_every=2, lr_schedule="cosine", swap=False)
    straight = train(cfg, data_dir, tmp_path / "a")

    class Stop(Exception):
        pass

    def stop(step, rec):
        if step == 3:
            raise Stop

    with pytest.raises(Stop):
        train(cfg, data_dir, tmp_path / "b", on_step=stop)
    resumed = train(cfg, data_dir, tmp_path / "b")
    assert resumed.start_step == 2
    sa, sb = (load_model(r.checkpoint)[0].state_dict() for r in (straight, resumed))
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert [r["lr"] for r in _log(tmp_path / "a")] == [r["lr"] for r in _log(tmp_path / "b")]
    with pytest.raises(InputError, match="another configuration"):  # its horizon is part of the schedule
        train(TrainConfig(**TINY, **NEW, max_steps=6, lr_schedule="cosine", swap=False), data_dir, tmp_path / "a")
    model, meta = load_model(straight.checkpoint)
    assert meta["train_config"]["swap"] is False and meta["train_config"]["lr_schedule"] == "cosine"
    assert (model.config.context, model.config.body.conditioning, model.config.hands.positions) == (8, "adaln", "rope")


def test_context_batches_hold_the_actors_frames_around_each_window(data_dir):
    clips = load_split(data_dir, "train")
    data = WindowData(clips, window=10, stride=10, mirror=False, swap=True, face=True, window_frame=True,
                      context=8, context_stride=4)
    b = data.batch(0, 6, seed=3)
    idx = data.indices(0, 6, seed=3)
    g = torch.Generator().manual_seed(__import__("remos_sim.train.data", fromlist=["_seed"])._seed(3, 2, 0))
    swapped = (torch.rand(2, len(idx), generator=g)[0] < 0.5).numpy()
    starts = [(c, s) for c, clip in enumerate(clips) for s in range(0, clip.num_frames - 10 + 1, 10)]
    for row, i in enumerate(idx.tolist()):
        c, s = starts[i]
        clip = clips[c]
        a_w, r_w = (clip.reactor, clip.actor) if swapped[row] else (clip.actor, clip.reactor)
        n = normalize(a_w[s : s + 10], r_w[s : s + 10], clip.skeleton, face=True, window_frame=True)
        f, inside = context_frames([s], clip.num_frames, 10, 8, 4)
        np.testing.assert_allclose(b.context_n[row].numpy(), context_in_window(a_w[f[0]], n, clip.skeleton),
                                   atol=1e-5)
        assert (b.context_inside[row].numpy() == inside[0]).all()
        np.testing.assert_allclose(b.actor_n[row].numpy(), n.actor, atol=1e-5)
    assert swapped.any() and (~swapped).any()
    assert not b.context_inside.all()  # windows at the clip's ends reach past it


def test_cli_train_takes_the_new_flags_and_rejects_bad_ones(data_dir, tmp_path, cli):
    run = tmp_path / "run"
    code, out, err = cli("train", "--data", data_dir, "-o", run, "--max-steps", "2", "--d-model", "16", "--layers", "1",
                         "--heads", "2", "--batch-size", "4", "--window", "10", "--conditioning", "adaln",
                         "--positions", "rope", "--context", "8", "--lr-schedule", "cosine", "--no-swap", "--quiet")
    assert code == 0, err
    doc = json.loads((run / "train_config.json").read_text())
    assert doc["train"]["swap"] is False and doc["train"]["mirror"] is True
    assert doc["model"]["context"] == 8 and doc["model"]["body"]["conditioning"] == "adaln"
    code, out, err = cli("train", "--data", data_dir, "-o", tmp_path / "r2", "--time-limit", "10",
                         "--lr-schedule", "cosine")
    assert code == 2 and err.startswith("error:") and "max_steps" in err and len(err.strip().splitlines()) == 1
    code, out, err = cli("train", "--data", data_dir, "-o", tmp_path / "r3", "--max-steps", "1", "--context", "2")
    assert code == 2 and err.startswith("error:") and not (tmp_path / "r3").exists()


@pytest.mark.slow
def test_the_gpu_path_runs_on_the_cpu_for_a_few_steps(tmp_path):
    data = tmp_path / "x"
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1", "PYTHON": sys.executable}
    subprocess.run([sys.executable, "-m", "remos_sim.cli", "synth", "-o", str(data), "--clips", "16"], env=env,
                   check=True, capture_output=True)
    out = tmp_path / "out"
    p = subprocess.run(["bash", str(REPO / "bench" / "train_gpu.sh"), str(data), str(out), "--device", "cpu",
                        "--max-steps", "3", "--d-model", "32", "--layers", "1", "--batch-size", "8",
                        "--val-clips", "2", "--val-samples", "1", "--val-steps", "2"],
                       env=env, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 3 and summary["device"] == "cpu" and summary["bf16"] is False
    model, meta = load_model(out / "model")
    c = model.config
    assert (c.body.conditioning, c.body.positions, c.context) == ("adaln", "rope", 40)
    assert meta["weights"] == "ema" and (out / "run" / "last.json").is_file()
    val = json.loads((out / "val.json").read_text())
    row = val["rows"]["ReMoS (GPU path)"]
    assert val["split"] == "val" and val["clips"] == 2 and math.isfinite(row["mpjpe"])
    assert summary["val"]["mpjpe"] == row["mpjpe"] and "GT" in val["rows"]
    assert summary["mjwarp"] in ("skipped: not a CUDA device", "skipped: bench/bench_mjwarp.py missing")


@pytest.mark.slow
def test_the_gpu_path_probes_its_length_to_fit_the_time_limit_and_resumes_with_it(tmp_path):
    data = make_dataset(tmp_path / "d", train=3, val=1, test=0, frames=30)
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1", "PYTHON": sys.executable}
    out = tmp_path / "out"
    cmd = ["bash", str(REPO / "bench" / "train_gpu.sh"), str(data), str(out), "--device", "cpu", "--time-limit", "40",
           "--d-model", "16", "--layers", "1", "--batch-size", "4", "--context", "8", "--val-clips", "1",
           "--val-samples", "1", "--val-steps", "1"]
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    plan = json.loads((out / "plan.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    assert plan["max_steps"] == summary["max_steps"] >= 10 and plan["probe_steps_per_second"] > 0
    cfg = json.loads((out / "run" / "train_config.json").read_text())["train"]
    assert cfg["max_steps"] == plan["max_steps"] and cfg["lr_schedule"] == "cosine"
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)  # the same command continues
    assert p.returncode == 0, p.stderr[-3000:]
    assert json.loads((out / "summary.json").read_text())["max_steps"] == plan["max_steps"]
