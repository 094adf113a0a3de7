"""The trainer: it learns, it resumes exactly, its data order is reproducible, bad input is one error line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file
from test_train_helpers import make_dataset

from remos_sim.motion.dataset import load_split
from remos_sim.nn import load_model
from remos_sim.train.data import WindowData, standardization
from remos_sim.train.trainer import TrainConfig, parse_duration, train

TINY = dict(d_model=16, layers=1, heads=2, batch_size=4, window=10, stride=10, val_windows=4)



@pytest.fixture(scope="module")
def data_dir(tmp_path_factory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("tiny") / "data", train=3, val=1, test=1, frames=20)


def _log(run: Path) -> list[dict]:
    return [json.loads(ln) for ln in (run / "log.jsonl").read_text().splitlines()]


@pytest.mark.slow
def test_tiny_model_overfits_a_tiny_set(tmp_path):
    d = make_dataset(tmp_path / "one", train=1, val=0, test=0, frames=10)
    cfg = TrainConfig(**{**TINY, "d_model": 32}, max_steps=150, lr=3e-3, mirror=False, swap=False,
                      checkpoint_every=1000)
    train(cfg, d, tmp_path / "run")
    losses = [r["loss"] for r in _log(tmp_path / "run")]
    first, last = sum(losses[:5]) / 5, sum(losses[-5:]) / 5
    assert last < first / 10, (first, last)


class _Crash(Exception):
    pass


def test_resume_after_a_crash_matches_an_uninterrupted_run(data_dir, tmp_path):
    cfg = TrainConfig(**TINY, max_steps=6, checkpoint_every=3, dropout=0.1)
    straight = train(cfg, data_dir, tmp_path / "a")

    def crash(step, rec):
        if step == 5:  # dies after step 5; its last checkpoint is step 3
            raise _Crash

    with pytest.raises(_Crash):
        train(cfg, data_dir, tmp_path / "b", on_step=crash)
    assert json.loads((tmp_path / "b" / "last.json").read_text())["step"] == 3
    resumed = train(cfg, data_dir, tmp_path / "b")
    assert resumed.start_step == 3 and resumed.step == 6
    ma, _ = load_model(straight.checkpoint)
    mb, _ = load_model(resumed.checkpoint)
    sa, sb = ma.state_dict(), mb.state_dict()
    assert sa.keys() == sb.keys()
    for k in sa:
        assert torch.equal(sa[k], sb[k]), k  # bit-identical
    ea, eb = (load_file(str(r.checkpoint / "ema.safetensors")) for r in (straight, resumed))
    assert ea.keys() == eb.keys() and all(torch.equal(ea[k], eb[k]) for k in ea)  # the weight EMA too
    # the log holds each step once, with the same losses
    la, lb = _log(tmp_path / "a"), _log(tmp_path / "b")
    assert [r["step"] for r in lb] == [1, 2, 3, 4, 5, 6]
    assert [r["loss"] for r in la] == [r["loss"] for r in lb]


def test_a_finished_run_resumed_with_more_steps_continues(data_dir, tmp_path):
    short = TrainConfig(**TINY, max_steps=2, checkpoint_every=100)
    train(short, data_dir, tmp_path / "r")
    res = train(TrainConfig(**TINY, max_steps=4, checkpoint_every=100), data_dir, tmp_path / "r")
    assert (res.start_step, res.step) == (2, 4)
    assert len(_log(tmp_path / "r")) == 4
    # a different model is not silently resumed
    from remos_sim.errors import InputError

    with pytest.raises(InputError, match="another configuration"):
        train(TrainConfig(**{**TINY, "d_model": 8}, max_steps=6), data_dir, tmp_path / "r")


def test_time_limit_stops_with_a_checkpoint(data_dir, tmp_path):
    res = train(TrainConfig(**TINY, time_limit=0.0), data_dir, tmp_path / "t")
    assert res.stopped_by == "time_limit" and res.step == 0
    assert (res.checkpoint / "model.safetensors").is_file()


@pytest.mark.parametrize("ablation", ["no-cascade", "no-diffusion", "no-costxa", "no-reaction-loss"])
def test_ablations_are_flags_of_the_same_trainer(data_dir, tmp_path, ablation):
    res = train(TrainConfig(**TINY, max_steps=1, ablation=ablation), data_dir, tmp_path / ablation)
    model, meta = load_model(res.checkpoint)
    rec = _log(tmp_path / ablation)[0]
    if ablation == "no-cascade":
        assert model.joint is not None and model.body is None and "joint/loss" in rec
    else:
        assert model.body is not None and "hands/loss" in rec
    assert model.config.diffusion == (ablation != "no-diffusion")
    assert (model.config.body.attention == "spatial-temporal") == (ablation == "no-costxa")
    assert meta["train_config"]["ablation"] == ablation


def test_batches_depend_only_on_seed_and_step(data_dir):
    clips = load_split(data_dir, "train")
    a = WindowData(clips, window=10, stride=5)
    b = WindowData(clips, window=10, stride=5)
    ba, bb = a.batch(7, 4, seed=1), b.batch(7, 4, seed=1)
    assert torch.equal(ba.reactor_n, bb.reactor_n) and torch.equal(ba.actor_n, bb.actor_n)
    assert not torch.equal(a.batch(8, 4, seed=1).reactor_n, ba.reactor_n)
    # one epoch visits every window once
    spe = a.steps_per_epoch(4)
    seen = torch.cat([a.indices(s, 4, seed=1) for s in range(spe)])
    assert len(set(seen.tolist())) == len(seen) == spe * 4


def test_standardization_matches_numpy(data_dir):
    import numpy as np

    from remos_sim.motion.normalize import normalize

    clips = load_split(data_dir, "train")
    d = WindowData(clips, window=10, stride=10, mirror=False, swap=False)
    mean, std = standardization(d)
    x = np.concatenate([normalize(c.actor, c.reactor, c.skeleton).reactor for c in clips]).astype(np.float64)
    np.testing.assert_allclose(mean.numpy(), x.mean(0), atol=1e-6)
    np.testing.assert_allclose(std.numpy(), x.std(0, ddof=1), atol=1e-6)


def test_parse_duration():
    assert parse_duration("90m") == 5400 and parse_duration("1.5h") == 5400 and parse_duration("30") == 30


def test_cli_train_and_bad_input(data_dir, tmp_path, cli):
    code, out, err = cli("train", "--data", data_dir, "-o", tmp_path / "run", "--max-steps", "2", "--d-model", "16",
                         "--layers", "1", "--heads", "2", "--batch-size", "4", "--window", "10", "--quiet")
    assert code == 0, err
    assert "trained steps 0..2" in out
    cfg = json.loads((tmp_path / "run" / "train_config.json").read_text())
    assert cfg["model"]["body"]["d_model"] == 16
    code, out, err = cli("train", "--data", tmp_path / "missing", "-o", tmp_path / "r2", "--max-steps", "1")
    assert code == 2 and err.startswith("error:") and len(err.strip().splitlines()) == 1
    code, out, err = cli("train", "--data", data_dir, "-o", tmp_path / "r3", "--max-steps", "1", "--window", "50")
    assert code == 2 and "frames a window needs" in err
    assert not (tmp_path / "r3" / "last.json").exists()
    code, out, err = cli("train", "--data", data_dir, "-o", tmp_path / "r4", "--time-limit", "soon")
    assert code == 2 and err.startswith("error:")


def test_exported_model_samples_bit_identically_to_the_run_checkpoint(data_dir, tmp_path):
    from remos_sim.motion.clip import load_pair
    from remos_sim.sampling import SampleConfig, synthesize
    from remos_sim.train.export import export_model, run_summary

    res = train(TrainConfig(**TINY, max_steps=2), data_dir, tmp_path / "run")
    out = export_model(tmp_path / "run", tmp_path / "ship")
    assert sorted(p.name for p in out.iterdir()) == ["config.json", "model.safetensors"]
    summary = run_summary(tmp_path / "run")
    assert summary["steps"] == 2 and summary["train_seconds"] > 0
    a, _ = load_model(res.checkpoint)
    a.load_state_dict({**a.state_dict(), **load_file(str(res.checkpoint / "ema.safetensors"))})
    b, meta = load_model(out)
    assert meta["steps"] == 2 and meta["weights"] == "ema"  # the run's weight EMA ships
    actor = load_pair(sorted((data_dir / "test").glob("*.npz"))[0]).actor
    cfg = SampleConfig(steps=3, samples=2)
    xa = synthesize(actor, a, cfg, seed=5)
    xb = synthesize(actor, b, cfg, seed=5)
    assert xa.shape == (2, *actor.shape)
    assert (xa == xb).all()
    assert not (synthesize(actor, b, cfg, seed=6) == xb).all()


def test_export_averages_the_weights_of_the_last_checkpoints(data_dir, tmp_path):
    from remos_sim.errors import CheckpointError
    from remos_sim.train.export import export_model

    train(TrainConfig(**TINY, max_steps=3, checkpoint_every=1, keep=5), data_dir, tmp_path / "run")
    out = export_model(tmp_path / "run", tmp_path / "ship", average=2)
    b, meta = load_model(out)
    assert meta["averaged_checkpoints"] == ["step_000002", "step_000003"]
    m2, m3 = (load_model(tmp_path / "run" / "checkpoints" / f"step_00000{k}")[0].state_dict() for k in (2, 3))
    for k, v in b.state_dict().items():
        if v.is_floating_point():
            torch.testing.assert_close(v, (0.5 * (m2[k].double() + m3[k].double())).float(), atol=1e-7, rtol=0)
    name = next(k for k, v in m3.items() if v.is_floating_point() and not torch.equal(m2[k], v))
    assert not torch.equal(b.state_dict()[name], m3[name])  # not simply the last checkpoint
    with pytest.raises(CheckpointError, match="fewer than"):
        export_model(tmp_path / "run", tmp_path / "ship4", average=4)


def test_weight_ema_follows_its_formula():
    from remos_sim.train.ema import WeightEMA

    net = torch.nn.Linear(3, 2).double()
    w0 = net.weight.detach().clone()
    ema = WeightEMA(net, decay=0.9)
    expect = w0.clone()
    for n in (1, 2, 3):
        with torch.no_grad():
            net.weight.add_(float(n))
        ema.update(net)
        d = min(0.9, (1 + n) / (10 + n))
        expect = d * expect + (1 - d) * net.weight.detach()
    torch.testing.assert_close(ema.shadow["weight"], expect, atol=1e-12, rtol=0)
    other = torch.nn.Linear(3, 2).double()
    ema.copy_to(other)
    assert torch.equal(other.weight, ema.shadow["weight"]) and torch.equal(other.bias, ema.shadow["bias"])


def test_a_run_killed_before_its_first_checkpoint_starts_again(data_dir, tmp_path):
    def crash(step, rec):
        raise _Crash

    cfg = TrainConfig(**TINY, max_steps=2, checkpoint_every=100)
    with pytest.raises(_Crash):
        train(cfg, data_dir, tmp_path / "k", on_step=crash)
    res = train(cfg, data_dir, tmp_path / "k")
    assert (res.start_step, res.step) == (0, 2) and [r["step"] for r in _log(tmp_path / "k")] == [1, 2]
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    from remos_sim.errors import InputError

    with pytest.raises(InputError, match="no checkpoint"):
        train(cfg, data_dir, tmp_path / "other")


@pytest.mark.slow
def test_two_data_parallel_processes_match_one(data_dir, tmp_path, cli):
    cfg = TrainConfig(**TINY, max_steps=3, checkpoint_every=100)
    one = train(cfg, data_dir, tmp_path / "one")
    code, out, err = cli("train", "--data", data_dir, "-o", tmp_path / "two", "--max-steps", "3", "--d-model", "16",
                         "--layers", "1", "--heads", "2", "--batch-size", "4", "--window", "10", "--stride", "10",
                         "--nproc", "2", "--threads", "1", "--quiet")
    assert code == 0, err
    a, _ = load_model(one.checkpoint)
    b, _ = load_model(tmp_path / "two" / "checkpoints" / "step_000003")
    sa, sb = a.state_dict(), b.state_dict()
    # Parameters whose true gradient is exactly 0 differ by Adam-amplified summation noise (up to ~lr), so they
    # are left out: biases in front of the output head's BatchNorm (the stage's final LayerNorm bias, fc.bias,
    # and the BatchNorm running mean that follows them) and the key half of attention biases (a constant added
    # to every logit of a softmax row). Everything else must agree to 5 % of one Adam step (lr = 1e-3): a
    # gradient that only one rank contributed to, or a batch split wrongly, moves a weight by a whole step.
    structural_zero = ("norm.bias", "head.fc.bias", "head.bn.running_mean")
    for k in sa:
        if k in {f"{s}.{n}" for s in ("body", "hands") for n in structural_zero}:
            continue
        x, y = sa[k], sb[k]
        if k.endswith("kv.bias"):
            x, y = x[x.shape[0] // 2 :], y[y.shape[0] // 2 :]  # the value half
        torch.testing.assert_close(y, x, atol=5e-5, rtol=1e-4, msg=k)
    assert len(_log(tmp_path / "two")) == 3
    code, _, err = cli("train", "--data", data_dir, "-o", tmp_path / "three", "--max-steps", "1", "--batch-size", "5",
                       "--nproc", "2")
    assert code == 2 and "multiple of --nproc" in err


def test_init_from_copies_a_checkpoint_and_rejects_another_network(data_dir, tmp_path):
    from remos_sim.errors import InputError
    from remos_sim.nn.cascade import build_model
    from remos_sim.train.trainer import _init_from

    src = train(TrainConfig(**TINY, max_steps=2), data_dir, tmp_path / "src")
    a, _ = load_model(src.checkpoint)
    cfg = TrainConfig(**TINY, max_steps=2, zero_snr=True, init_from=str(src.checkpoint))
    fresh = build_model(cfg.model_config(a.skeleton))
    _init_from(fresh, str(src.checkpoint))
    for k, v in a.state_dict().items():
        assert torch.equal(fresh.state_dict()[k], v), k
    tuned = train(cfg, data_dir, tmp_path / "tuned")  # a fine-tuning run from it trains and checkpoints
    b, _ = load_model(tuned.checkpoint)
    assert b.config.zero_snr and not a.config.zero_snr
    other = build_model(TrainConfig(**{**TINY, "d_model": 8}, max_steps=1).model_config(a.skeleton))
    with pytest.raises(InputError, match="differs"):
        _init_from(other, str(src.checkpoint))
    deeper = build_model(TrainConfig(**{**TINY, "layers": 2}, max_steps=1).model_config(a.skeleton))
    with pytest.raises(InputError, match="differs"):  # a layer more is no warm start: only the context input may be new
        _init_from(deeper, str(src.checkpoint))
    # a run with the actor's context starts from a checkpoint without it: every weight of the checkpoint is
    # copied, the context input keeps its own initialization; the other way round is refused
    ctx_cfg = TrainConfig(**TINY, max_steps=1, context=8).model_config(a.skeleton)
    torch.manual_seed(0)
    ctx = build_model(ctx_cfg)
    init = {k: v.clone() for k, v in ctx.state_dict().items()}
    kept = _init_from(ctx, str(src.checkpoint))
    assert kept and all(k.startswith("body.") and "context" in k for k in kept), kept
    for k, v in ctx.state_dict().items():
        assert torch.equal(v, init[k] if k in kept else a.state_dict()[k]), k
    ctx_run = train(TrainConfig(**TINY, max_steps=1, context=8), data_dir, tmp_path / "ctx")
    with pytest.raises(InputError, match="differs"):
        _init_from(build_model(cfg.model_config(a.skeleton)), str(ctx_run.checkpoint))


def test_a_run_written_before_new_options_resumes(data_dir, tmp_path):
    """A run folder whose stored configuration lacks options added later (at their defaults) resumes."""
    run = tmp_path / "old"
    train(TrainConfig(**TINY, max_steps=1), data_dir, run)
    doc = json.loads((run / "train_config.json").read_text())
    for key in ("zero_snr", "init_from", "window_frame", "ema_decay"):
        doc["train"].pop(key)
    doc["model"].pop("zero_snr")
    (run / "train_config.json").write_text(json.dumps(doc))
    assert train(TrainConfig(**TINY, max_steps=2), data_dir, run).step == 2


def test_data_parallel_on_a_data_set_smaller_than_the_batches(tmp_path, cli):
    """2 processes x batch 32 on 12 training windows and a 6-window validation split end with a checkpoint,
    and rank 0's validation loss (on the whole validation batch, with one process's noise) is one process's
    within 1 % (the weights agree to Adam-amplified summation noise, see the test above; measured 0.1 %). It was a
    traceback: the validation batch was noised as if it were a rank's 16-row shard of the training batch."""
    data = make_dataset(tmp_path / "small", train=3, val=2, test=0, frames=30)
    small = dict(TINY, batch_size=32)
    small.pop("val_windows")  # the default (256): all 6 validation windows
    flags = ("--d-model", "16", "--layers", "1", "--heads", "2", "--window", "10", "--stride", "10", "--threads", "1",
             "--quiet", "--max-steps", "2")  # fmt: skip
    one = train(TrainConfig(**small, max_steps=2), data, tmp_path / "one")
    code, _, err = cli("train", "--data", data, "-o", tmp_path / "two", "--nproc", "2", *flags)
    assert code == 0, err
    assert (tmp_path / "two" / "checkpoints" / "step_000002" / "model.safetensors").is_file()
    got, ref = _log(tmp_path / "two")[-1], _log(one.run_dir)[-1]
    assert got["step"] == ref["step"] == 2
    assert got["val_loss"] == pytest.approx(ref["val_loss"], rel=1e-2)
