"""Evaluation metrics against references, the baselines, the feature extractor and the eval verb."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from test_train_helpers import make_clip, make_dataset

from remos_sim.eval import baselines, metrics
from remos_sim.eval.evaluate import EvalConfig, baseline_samples, score
from remos_sim.eval.features import load_extractor, save_extractor, train_extractor
from remos_sim.eval.table import family_table, markdown_table, text_table
from remos_sim.skeleton import SMPLH52


def test_mpjpe_and_mpjve_hand_example():
    gt = np.zeros((3, 2, 3))
    pred = gt.copy()
    pred[:, 0, 0] = 0.01  # joint 0 off by 10 mm in every frame, joint 1 exact -> MPJPE 5 mm, MPJVE 0
    assert metrics.mpjpe(pred, gt) == pytest.approx(5.0, abs=1e-9)
    assert metrics.mpjve(pred, gt) == pytest.approx(0.0, abs=1e-9)
    pred[2, 1, 2] = 0.004  # one velocity of joint 1 off by 4 mm: 1 of 4 velocities
    assert metrics.mpjve(pred, gt) == pytest.approx(1.0, abs=1e-9)


def test_frechet_distance_of_gaussians_closed_form():
    # diagonal covariances: ||mu1-mu2||^2 + sum (s1 + s2 - 2 sqrt(s1 s2))
    mu1, mu2 = np.array([0.0, 1.0]), np.array([1.0, 3.0])
    c1, c2 = np.diag([1.0, 4.0]), np.diag([9.0, 1.0])
    expect = 1 + 4 + (1 + 9 - 2 * 3) + (4 + 1 - 2 * 2)
    assert metrics.frechet_distance(mu1, c1, mu2, c2) == pytest.approx(expect, abs=1e-9)
    rng = np.random.default_rng(0)
    a = rng.normal(size=(4000, 3))
    assert metrics.fid(a, a) == pytest.approx(0.0, abs=1e-9)
    assert metrics.fid(a + 2.0, a) == pytest.approx(12.0, abs=1e-6)  # mean shift only


def test_diversity_and_multimodality():
    rng = np.random.default_rng(0)
    e = rng.normal(size=(2000, 8))
    # E||x - y|| for x, y ~ N(0, I_8): sqrt(2) * E chi_8 = sqrt(2) * 2.7360
    assert metrics.diversity(e, pairs=20000) == pytest.approx(np.sqrt(2) * 2.7360, rel=0.02)
    emb = np.zeros((3, 2, 1))
    emb[:, 1, 0] = [1.0, 2.0, 3.0]  # per actor, the two samples are 1, 2, 3 apart
    mm, ci = metrics.multimodality(emb)
    assert mm == pytest.approx(2.0) and ci == pytest.approx(1.96 * 1.0 / np.sqrt(3))


def test_bootstrap_intervals_match_the_normal_theory_of_a_mean():
    """The 95 % bootstrap interval of a mean of 400 N(0, 1) values is the textbook mean +- 1.96 / sqrt(400)
    to about 10 %; a statistic's interval (bootstrap_interval, used for FID) equals it for the mean."""
    x = np.random.default_rng(1).standard_normal(400)
    mean, lo, hi = metrics.bootstrap_mean(x)
    assert mean == pytest.approx(x.mean()) and lo < mean < hi
    half = 1.96 * x.std(ddof=1) / np.sqrt(len(x))
    assert (hi - lo) / 2 == pytest.approx(half, rel=0.1) and (lo + hi) / 2 == pytest.approx(mean, abs=0.02)
    lo2, hi2 = metrics.bootstrap_interval(lambda idx: x[idx].mean(), len(x), resamples=2000)
    assert (hi2 - lo2) / 2 == pytest.approx(half, rel=0.1)
    assert np.isnan(metrics.bootstrap_mean([np.nan])[0]) and np.isnan(metrics.bootstrap_interval(np.mean, 1)[0])


def test_mirrored_actor_baseline_is_a_reflection_onto_the_reactor_root():
    clip = make_clip(0, frames=5)
    sk = clip.skeleton
    out = baselines.mirrored_actor(clip.actor, clip.reactor[:, 0], sk)
    np.testing.assert_allclose(out[:, 0, :2], clip.reactor[:, 0, :2], atol=1e-5)  # root onto the reactor's
    np.testing.assert_allclose(out[:, 0, 2], clip.actor[:, 0, 2], atol=1e-6)  # heights kept
    # a reflection keeps every bone length
    np.testing.assert_allclose(sk.bone_lengths(out), sk.bone_lengths(clip.actor)[:, _mirror_bones(sk)], atol=1e-5)
    # the mirrored actor's left wrist lies where the actor's right wrist's mirror image is
    lw, rw = sk.index("left_wrist"), sk.index("right_wrist")
    d_l = np.linalg.norm(out[:, lw] - clip.actor[:, 0], axis=-1)
    d_r = np.linalg.norm(clip.actor[:, rw] - out[:, 0], axis=-1)
    np.testing.assert_allclose(d_l, d_r, atol=1e-5)


def _mirror_bones(sk):
    child_to_bone = {int(c): i for i, (_, c) in enumerate(sk.bones)}
    return [child_to_bone[sk.mirror[int(c)]] for _, c in sk.bones]


def test_mean_place_is_found_again_in_the_actor_heading_frame():
    # reactors placed 1.2 m in front of and 0.3 m beside the actor: mean_place recovers the offset, and
    # place_root puts a root there whatever way the actor faces
    clips = []
    for k, yaw in enumerate((0.0, 1.0, 2.5)):
        c = make_clip(k, frames=5)
        rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        actor = (c.actor.astype(np.float64) - c.actor[:, :1]) @ rot.T + c.actor[:, :1]
        fwd, side = baselines.heading(actor, SMPLH52)
        reactor = actor + (1.2 * fwd + 0.3 * side)[:, None, :]
        clips.append(c.replace(actor=actor.astype(np.float32), reactor=reactor.astype(np.float32)))
    off = baselines.mean_place(clips)
    np.testing.assert_allclose(off, [1.2, 0.3], atol=1e-5)
    for c in clips:
        np.testing.assert_allclose(baselines.place_root(c.actor, off, SMPLH52), c.reactor[:, 0], atol=1e-5)


def test_mean_pose_baseline_follows_the_actor_root():
    clip = make_clip(1, frames=6)
    mean_n = np.zeros((SMPLH52.num_joints, 3))
    mean_n[:, 1] = 1.0
    out = baselines.mean_pose(clip.actor, mean_n, SMPLH52)
    np.testing.assert_allclose(out[:, 0], clip.actor[:, 0] + [0, 1.0, 0], atol=1e-6)


def test_mean_pose_baseline_puts_back_a_reactor_held_in_the_actors_frame():
    # training pairs: one reactor pose at one place in front of the actor, the pair at three headings;
    # the baseline rebuilds that reactor for a test actor at a fourth heading, from training_means alone
    c = make_clip(3, frames=8)
    actor0 = c.actor.astype(np.float64)
    pose = actor0[0] - actor0[0, 0] + [0.9, -0.2, 0.0]  # (J, 3) relative to the actor's root
    reactor0 = actor0[:, :1] + pose

    def turned(yaw):
        rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        return [((x - actor0[:1, :1]) @ rot.T + actor0[:1, :1] + [0.3, -0.5, 0]).astype(np.float32)
                for x in (actor0, reactor0)]

    train = [c.replace(actor=a, reactor=r) for a, r in map(turned, (0.0, 1.3, -2.0))]
    means = baselines.training_means(train)
    actor, reactor = turned(2.6)
    test = c.replace(actor=actor, reactor=reactor)
    (rebuilt,) = baseline_samples([test], means)["Mean pose"]
    np.testing.assert_allclose(rebuilt[0], reactor, atol=1e-5)
    assert set(baseline_samples([test], means)) == {"Mean pose", "Mirrored actor (mean place)",
                                                    "Mirrored actor (oracle place)"}
    assert set(baseline_samples([test])) == {"Mirrored actor (oracle place)"}


def test_score_is_zero_for_the_ground_truth_and_grows_with_error(tmp_path):
    clips = [make_clip(i, frames=40, family=("slow", "fast")[i % 2]) for i in range(6)]
    net_b, _ = train_extractor(clips, "body", steps=20, batch=8, window=20)
    net_h, _ = train_extractor(clips, "hands", steps=20, batch=8, window=20)
    save_extractor(tmp_path / "fx", SMPLH52, {"body": net_b, "hands": net_h}, meta={})
    ex = load_extractor(tmp_path / "fx")
    cfg = EvalConfig(feature_window=20, feature_stride=10)
    exact = score(clips, [c.reactor[None] for c in clips], ex, cfg)
    assert exact["mpjpe"] == pytest.approx(0.0, abs=1e-6) and exact["mpjve"] == pytest.approx(0.0, abs=1e-6)
    # few windows for 32 dimensions: the covariances are singular and sqrtm is good to ~1e-6 there
    assert exact["fid_body"] == pytest.approx(0.0, abs=1e-4) and exact["fid_hands"] == pytest.approx(0.0, abs=1e-4)
    twice = score(clips, [np.stack([c.reactor, c.reactor]) for c in clips], ex, cfg)
    assert twice["multimodality"] == pytest.approx(0.0)
    noisy = score(clips, [np.stack([c.reactor + 0.05, c.reactor - 0.05]) for c in clips], ex, cfg)
    assert noisy["mpjpe"] == pytest.approx(50 * np.sqrt(3), rel=1e-4)
    # by family: the "fast" clips get 2 cm more error than the "slow" ones (float32 clips: to 1e-3 mm)
    shifted = score(clips, [c.reactor[None] + (0.02 if c.meta["family"] == "fast" else 0.0) for c in clips], ex, cfg)
    assert shifted["mpjpe_by_family"] == pytest.approx({"fast": 20 * np.sqrt(3), "slow": 0.0}, abs=1e-3)
    assert shifted["mpjpe"] == pytest.approx(10 * np.sqrt(3), abs=1e-3)
    # every clip of a family has the same error: its interval over clips is that point
    assert family_table({"rows": {"x": shifted, "y": {"mpjpe": 1.0}}}).splitlines()[2] == \
        "| x | 34.6 [34.6, 34.6] | 0.0 [0.0, 0.0] |"
    assert noisy["mpjpe_ci95"] == pytest.approx([50 * np.sqrt(3)] * 2, rel=1e-4)
    lo, hi = shifted["mpjpe_ci95"]
    assert 0.0 <= lo < shifted["mpjpe"] < hi <= 20 * np.sqrt(3) + 1e-3
    assert noisy["fid_body_ci95"][0] <= noisy["fid_body"] * 1.5 and noisy["fid_body_ci95"][1] >= 0.0
    assert family_table({"rows": {"y": {"mpjpe": 1.0}}}) == ""
    assert "mpjpe_but_shadow_walk" not in shifted  # no shadow walking among these families
    # with shadow walking: the overall MPJPE of the other families' clips, beside the families
    walk = [c.replace(meta={**c.meta, "family": "shadow_walk"}) if c.meta["family"] == "fast" else c for c in clips]
    walked = score(walk, [c.reactor[None] + (0.02 if c.meta["family"] == "shadow_walk" else 0.0) for c in walk],
                   None, cfg)
    assert walked["mpjpe_but_shadow_walk"] == pytest.approx(0.0, abs=1e-3) and walked["mpjpe"] > 10
    header, _, row = family_table({"rows": {"x": walked}}).splitlines()
    assert header.endswith("| all but shadow_walk |") and row.endswith("| 0.0 [0.0, 0.0] |")
    assert "by interaction family" in text_table({"rows": {"x": shifted}})
    assert "by interaction family" not in text_table({"rows": {"y": {"mpjpe": 1.0}}})
    assert noisy["fid_body"] > exact["fid_body"] and noisy["fid_hands"] is not None
    assert noisy["multimodality"] > 0
    table = text_table({"rows": {"GT": {"diversity": 1.0}, "x": noisy}})
    assert "MPJPE" in table and "86.6" in table
    assert markdown_table({"rows": {"x": noisy}}).count("|") > 8


def test_extractor_round_trip_and_corrupt_file(tmp_path):
    clips = [make_clip(i, frames=40, family=("slow", "fast")[i % 2]) for i in range(4)]
    net, _ = train_extractor(clips, "body", steps=5, batch=4, window=20)
    save_extractor(tmp_path / "fx", SMPLH52, {"body": net}, meta={})
    ex = load_extractor(tmp_path / "fx")
    a = ex.embed(clips[0].actor, clips[0].reactor, "body", window=20, stride=10)
    with torch.no_grad():
        from remos_sim.eval.features import reactor_features_input

        x = reactor_features_input(clips[0].actor, clips[0].reactor, SMPLH52, "body")
        b = net(torch.from_numpy(np.stack([x[s : s + 20] for s in (0, 10, 20)]))).numpy()
    np.testing.assert_array_equal(a, b)
    (tmp_path / "fx" / "body.safetensors").write_bytes(b"not a file")
    from remos_sim.errors import CheckpointError

    with pytest.raises(CheckpointError):
        load_extractor(tmp_path / "fx")


def test_extractor_accuracy_leaves_out_families_it_was_not_trained_on():
    # The shipped extractor knows the generator's seven v4 families; clips of families added later
    # (or with no family) must not break the accuracy over the known ones.
    from remos_sim.eval.features import accuracy

    clips = [make_clip(i, frames=40, family=("slow", "fast")[i % 2]) for i in range(4)]
    net, _ = train_extractor(clips, "body", steps=5, batch=4, window=20)
    acc = accuracy(net, clips, net.cfg.classes)
    assert accuracy(net, [*clips, make_clip(9, frames=40, family="handover")], net.cfg.classes) == acc
    assert accuracy(net, [make_clip(9, frames=40, family="handover")], net.cfg.classes) == 0.0


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny checkpoint (2 steps) and a tiny extractor on a tiny data set."""
    from remos_sim.train.trainer import TrainConfig, train

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("ev")
    data = make_dataset(root / "data", train=4, val=1, test=2, frames=20)
    res = train(TrainConfig(d_model=16, layers=1, heads=2, batch_size=4, window=10, stride=10, max_steps=2),
                data, root / "run")
    from remos_sim.motion.dataset import load_split

    clips = load_split(data, "train")
    nets = {p: train_extractor(clips, p, steps=5, batch=4, window=10)[0] for p in ("body", "hands")}
    save_extractor(root / "fx", SMPLH52, nets, meta={})
    return data, res.checkpoint, root / "fx"


def test_eval_cli_writes_table2_json(trained, tmp_path, cli):
    data, ckpt, fx = trained
    out = tmp_path / "res.json"
    code, stdout, err = cli("eval", "--checkpoint", ckpt, "--data", data, "--features", fx, "--samples", "2",
                            "--steps", "3", "-o", out, "--quiet")
    assert code == 0, err
    res = json.loads(out.read_text())
    baselines_ = ["Mean pose", "Mirrored actor (mean place)", "Mirrored actor (oracle place)"]
    assert list(res["rows"]) == ["GT", "ReMoS", *baselines_]
    for row in ("ReMoS", *baselines_):
        for k in ("mpjpe", "mpjve", "fid_body", "fid_hands", "diversity"):
            assert np.isfinite(res["rows"][row][k]), (row, k)
    assert "MPJPE (mm)" in stdout and "Mirrored actor" in stdout
    # the same seed gives the same numbers
    code, _, err = cli("eval", "--checkpoint", ckpt, "--data", data, "--features", fx, "--samples", "2",
                       "--steps", "3", "-o", tmp_path / "res2.json", "--quiet", "--no-baselines")
    assert code == 0, err
    res2 = json.loads((tmp_path / "res2.json").read_text())
    assert res2["rows"]["ReMoS"]["mpjpe"] == res["rows"]["ReMoS"]["mpjpe"]
    # an existing output is not overwritten
    code, _, err = cli("eval", "--checkpoint", ckpt, "--data", data, "--features", fx, "-o", out)
    assert code == 2 and "already exists" in err


def test_eval_physics_rows_with_and_without_contact_guidance(trained, tmp_path, cli):
    from remos_sim.eval.table import FIDELITY_COLUMNS, PHYSICS_COLUMNS

    data, ckpt, _ = trained
    code, _, err = cli("eval", "--checkpoint", ckpt, "--data", data, "--no-features", "--physics-hands")
    assert code == 2 and err.startswith("error:") and "--physics" in err
    out = tmp_path / "phys.json"
    code, stdout, err = cli("eval", "--checkpoint", ckpt, "--data", data, "--no-features", "--samples", "1",
                            "--steps", "3", "--max-clips", "1", "--guidance", "none", "contact", "--contact-no-sim",
                            "--physics", "--no-baselines", "-o", out, "--quiet")
    assert code == 0, err
    rows = json.loads(out.read_text())["rows"]
    assert list(rows) == ["GT", "ReMoS (none guidance)", "ReMoS (contact guidance)"]
    for name, row in rows.items():
        for k, _ in PHYSICS_COLUMNS:
            assert np.isfinite(row["physics"][k]), (name, k)
        # the contact fidelity against the contacts the tracked GT reactor makes (these clips plan none):
        # a key each, None (JSON null) where no clip defines it
        for k, _ in FIDELITY_COLUMNS:
            v = row["physics"][k]
            assert v is None or 0.0 <= v <= 1.0, (name, k, v)
    assert rows["ReMoS (contact guidance)"]["guidance"] == "contact"
    assert "Physical plausibility" in stdout and "Inter-person pen." in stdout
    # the guidance changed the samples (the same seed otherwise gives the same reaction)
    assert rows["ReMoS (contact guidance)"]["mpjpe"] != rows["ReMoS (none guidance)"]["mpjpe"]


@pytest.mark.slow
def test_eval_on_ray_equals_serial(trained, tmp_path, cli):
    pytest.importorskip("ray")
    data, ckpt, fx = trained
    rows = {}
    for name, extra in (("serial", ()), ("ray", ("--ray",))):
        out = tmp_path / f"{name}.json"
        code, _, err = cli("eval", "--checkpoint", ckpt, "--data", data, "--features", fx, "--samples", "2",
                           "--steps", "3", "--no-baselines", "-o", out, "--quiet", *extra)
        assert code == 0, err
        rows[name] = json.loads(out.read_text())["rows"]
    for row in ("GT", "ReMoS"):
        a, b = rows["serial"][row], rows["ray"][row]
        assert {k: v for k, v in a.items() if k != "seconds_per_clip"} == \
            {k: v for k, v in b.items() if k != "seconds_per_clip"}, row
    code, _, err = cli("eval", "--checkpoint", ckpt, "--data", data, "--address", "auto", "--no-features")
    assert code == 2 and err.startswith("error:") and "--ray" in err


def test_eval_pairs_of_samples(trained, tmp_path, cli):
    from remos_sim.motion.clip import load_pair, save_pair

    data, ckpt, fx = trained
    ref = sorted((data / "test").glob("*.npz"))[0]
    c = load_pair(ref)
    save_pair(c.replace(reactor_samples=np.stack([c.reactor + 0.01, c.reactor])), tmp_path / ref.name)
    code, out, err = cli("eval", "--pairs", tmp_path / ref.name, "--data", data, "--features", fx,
                         "-o", tmp_path / "p.json", "--quiet")
    assert code == 0, err
    row = json.loads((tmp_path / "p.json").read_text())["rows"]["samples"]
    assert row["mpjpe"] == pytest.approx(0.5 * 10 * np.sqrt(3), rel=1e-3)
    assert row["mpjpe_best"] == pytest.approx(0.0, abs=1e-3)
    # without --data, the ground truth is the file's reactor_reference (what `remos-sim sample` writes)
    other = c.replace(reactor_samples=np.stack([c.reactor + 0.02, c.reactor]),
                      extras={"reactor_reference": c.reactor})
    save_pair(other, tmp_path / "sampled.npz")
    code, out, err = cli("eval", "--pairs", tmp_path / "sampled.npz", "--features", fx, "--quiet")
    assert code == 0, err
    assert "samples" in out and "17.3" in out  # 0.5 * 20 mm * sqrt(3)
    save_pair(c, tmp_path / "plain.npz")
    code, out, err = cli("eval", "--pairs", tmp_path / "plain.npz", "--features", fx)
    assert code == 2 and "no ground truth" in err
    code, out, err = cli("eval", "--features", fx)
    assert code == 2 and "needs --data" in err


def _one_line_error(code, err):
    assert code == 2, err
    assert err.startswith("error:") and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_eval_bad_input(trained, tmp_path, cli):
    from remos_sim.motion.clip import load_pair, save_pair
    from remos_sim.skeleton import SMPLH22

    data, ckpt, fx = trained
    # a missing and a corrupt checkpoint
    _one_line_error(*cli("eval", "--checkpoint", tmp_path / "nope", "--data", data, "--features", fx)[::2])
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "config.json").write_text("{not json")
    (bad / "model.safetensors").write_bytes(b"xx")
    _one_line_error(*cli("eval", "--checkpoint", bad, "--data", data, "--features", fx)[::2])
    # a data set on another skeleton (22 body joints against the 52-joint checkpoint)
    c = load_pair(sorted((data / "test").glob("*.npz"))[0])
    body = c.replace(actor=c.actor[:, :22], reactor=c.reactor[:, :22], skeleton=SMPLH22, body_only=True)
    save_pair(body, tmp_path / "d22" / "test" / "a.npz")
    code, _, err = cli("eval", "--checkpoint", ckpt, "--data", tmp_path / "d22", "--no-features")
    _one_line_error(code, err)
    assert "does not match" in err
    # a clip shorter than the model's window
    short = c.replace(actor=c.actor[:5], reactor=c.reactor[:5])
    save_pair(short, tmp_path / "ds" / "test" / "a.npz")
    code, _, err = cli("eval", "--checkpoint", ckpt, "--data", tmp_path / "ds", "--no-features")
    _one_line_error(code, err)
    assert "window" in err
    # NaN in a clip
    arrays = dict(np.load(sorted((data / "test").glob("*.npz"))[0]))
    arrays["actor"][3, 2, 1] = np.nan
    (tmp_path / "dn" / "test").mkdir(parents=True)
    np.savez(tmp_path / "dn" / "test" / "a.npz", **arrays)
    code, _, err = cli("eval", "--checkpoint", ckpt, "--data", tmp_path / "dn", "--no-features")
    _one_line_error(code, err)
    assert "NaN" in err
    # a missing feature extractor
    _one_line_error(*cli("eval", "--checkpoint", ckpt, "--data", data, "--features", tmp_path / "nofx")[::2])


def test_shipped_checkpoint_and_features_load_and_agree():
    from remos_sim.nn import load_model

    models = Path(__file__).resolve().parents[1] / "models"
    model, meta = load_model(models / "remos-synth")
    ex = load_extractor(models / "features-synth")
    assert model.skeleton.name == ex.skeleton.name == "smplh52"
    assert model.has_hands and set(ex.nets) == {"body", "hands"}
    assert (models / "remos-synth" / "MODEL_CARD.md").is_file()
    assert (models / "features-synth" / "MODEL_CARD.md").is_file()
    assert (models / "remos-synth" / "model.safetensors").stat().st_size < 20e6  # small enough for git


def test_physics_rows_leave_undefined_values_out_and_split_by_family():
    """A clip that plans no contact (NaN recall) is left out of the recall means, overall and per family;
    a family where no clip defines it gets None (JSON null), and the text table shows the recalls."""
    from remos_sim.eval.evaluate import physics_metrics

    clips = [make_clip(k, 10, fam) for k, fam in enumerate(("slow", "fast", "slow"))]
    recall = {id(clips[0]): 0.5, id(clips[1]): float("nan"), id(clips[2]): 1.0}

    def physics(clip, reactor):
        return {"residual_force_N": 2.0, "contact_recall_touch": recall[id(clip)],
                "contact_recall_near": recall[id(clip)]}

    m = physics_metrics(clips, [c.reactor[None] for c in clips], physics)
    row, by_family = m["physics"], m["physics_by_family"]
    assert row == {"residual_force_N": 2.0, "contact_recall_touch": 0.75, "contact_recall_near": 0.75}
    # the interval over clips: a constant metric has a point interval; the recall's spans the two defined clips
    assert m["physics_ci95"]["residual_force_N"] == [2.0, 2.0]
    assert m["physics_ci95"]["contact_recall_touch"] == [0.5, 1.0]
    assert by_family["slow"]["contact_recall_touch"] == 0.75 and by_family["fast"]["contact_recall_touch"] is None
    text = text_table({"rows": {"m": {"physics": row, "physics_by_family": by_family}}})
    assert "Contact fidelity" in text and "0.75 / 0.75" in text and "- / -" in text
