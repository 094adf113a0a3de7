"""Synthesis of reactions: windows, seeds, editing, body-only clips, and the ``sample`` verb."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from test_nn_poses import moving_person

from remos_sim.errors import InputError, SkeletonError
from remos_sim.motion.clip import PairClip, load_pair, save_pair
from remos_sim.motion.normalize import facing_yaw, normalize, rotate_z
from remos_sim.nn import DenoiserConfig, ModelConfig, build_model, load_model, save_model
from remos_sim.sampling import Edit, SampleConfig, synthesize, synthesize_clip, window_plan
from remos_sim.skeleton import SMPLH22, SMPLH52, Skeleton

W = 8
TINY = DenoiserConfig(d_model=32, layers=1, heads=2, ff_mult=2)


def toy_clip(N: int = 20, skeleton=SMPLH52, body_only: bool = False) -> PairClip:
    actor = moving_person(N, skeleton=skeleton)
    reactor = moving_person(N, y=0.6, face_back=True, phase=0.5, skeleton=skeleton)
    return PairClip(actor=actor, reactor=reactor, skeleton=skeleton, fps=20.0, body_only=body_only)


def toy_model(skeleton=SMPLH52, **kw):
    """An untrained model whose standardization is fitted to the toy clip (outputs near a plausible pose)."""
    torch.manual_seed(0)
    model = build_model(ModelConfig.for_skeleton(skeleton, window=W, body=TINY, hands=TINY, **kw))
    n = normalize(toy_clip(40, skeleton).actor, toy_clip(40, skeleton).reactor, skeleton)
    model.set_standardization(torch.as_tensor(n.reactor.mean(0)), torch.full((skeleton.num_joints, 3), 0.05))
    return model.eval()


@pytest.fixture(scope="module")
def model():
    return toy_model()


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory, model):
    return save_model(tmp_path_factory.mktemp("ckpt") / "m", model, meta={"steps": 0})


def test_window_plan_covers_the_clip_with_overlap():
    for N in (8, 9, 20, 33):
        starts = window_plan(N, W, 3)
        assert starts[0] == 0 and starts[-1] == N - W
        for a, b in zip(starts, starts[1:], strict=False):
            assert a < b and b + 3 <= a + W  # each window shares at least 3 frames with the last
    with pytest.raises(InputError, match="shorter than the model's window of 8"):
        window_plan(7, W, 3)


def test_synthesize_shapes_and_seeds(model):
    actor = toy_clip(20).actor
    cfg = SampleConfig(steps=5, samples=3)
    a = synthesize(actor, model, cfg, seed=1)
    assert a.shape == (3, 20, 52, 3) and a.dtype == np.float32 and np.isfinite(a).all()
    assert np.array_equal(a, synthesize(actor, model, cfg, seed=1))
    assert not np.array_equal(a, synthesize(actor, model, cfg, seed=2))
    assert not np.array_equal(a[0], a[1])  # samples differ
    # fingers stay attached to their wrists: world finger = wrist + normalized offset
    assert np.abs(a[..., 22:, :] - a[..., SMPLH52.hand_wrist, :]).max() < 0.5


def test_saved_and_reloaded_checkpoint_samples_bit_identically(model, ckpt):
    actor = toy_clip(12).actor
    cfg = SampleConfig(steps=4, samples=2)
    loaded, _ = load_model(ckpt)
    assert np.array_equal(synthesize(actor, model, cfg, seed=5), synthesize(actor, loaded, cfg, seed=5))


@pytest.mark.parametrize("sampler, windows", [("ddim", "chain"), ("ddpm", "chain"), ("ddim", "fuse")])
def test_editing_returns_controlled_joints_and_keyframes_exactly(model, sampler, windows):
    if sampler == "ddpm":  # all T steps: a shorter schedule keeps the test fast
        model = toy_model(T=50)
    clip = toy_clip(20)
    edit = Edit.controlled_joints(clip.reactor, SMPLH52, ["right_wrist", "left_index2"]) | Edit.keyframes(
        clip.reactor, [0, 13, 19]
    )
    cfg = SampleConfig(sampler=sampler, steps=5, samples=2, windows=windows)
    out = synthesize(clip.actor, model, cfg, edit=edit)
    for s in range(2):
        assert np.array_equal(out[s][edit.mask], clip.reactor[edit.mask])
        assert not np.allclose(out[s][~edit.mask], clip.reactor[~edit.mask])


def test_body_only_skips_the_hand_stage(model):
    clip = toy_clip(10, body_only=True)
    out = synthesize_clip(clip, model, SampleConfig(steps=3))
    offsets = out[0][:, 22:] - out[0][:, SMPLH52.hand_wrist]
    mean = np.broadcast_to(model.mean[22:].numpy(), offsets.shape)  # in the actor's facing frame
    np.testing.assert_allclose(offsets, rotate_z(mean, facing_yaw(clip.actor, SMPLH52)), atol=1e-5)


@pytest.mark.parametrize("windows", ["chain", "fuse"])
@pytest.mark.parametrize("kw", [{"cascade": False}, {"diffusion": False}])
def test_ablation_variants_sample(kw, windows):
    m = toy_model(**kw)
    out = synthesize(toy_clip(10).actor, m, SampleConfig(steps=3, samples=2, windows=windows))
    assert out.shape == (2, 10, 52, 3) and np.isfinite(out).all()


def test_body_only_skeleton_model():
    m = toy_model(SMPLH22)
    assert not m.has_hands
    out = synthesize(toy_clip(10, SMPLH22).actor, m, SampleConfig(steps=3))
    assert out.shape == (1, 10, 22, 3)


def test_bad_actor_is_rejected(model):
    with pytest.raises(SkeletonError, match="22 joints.*52"):
        synthesize(toy_clip(10, SMPLH22).actor, model)
    with pytest.raises(SkeletonError, match="does not match"):
        synthesize_clip(toy_clip(10, SMPLH22), model)
    with pytest.raises(InputError, match="shorter than the model's window"):
        synthesize(toy_clip(5).actor, model)
    bad = toy_clip(10).actor.copy()
    bad[3, 4, 1] = np.nan
    with pytest.raises(InputError, match="NaN"):
        synthesize(bad, model)


# The `sample` verb -------------------------------------------------------------------------------


@pytest.fixture
def pair_file(tmp_path):
    return save_pair(toy_clip(20), tmp_path / "pair.npz")


def test_cli_sample_writes_samples_and_provenance(cli, tmp_path, pair_file, ckpt):
    out = tmp_path / "out.npz"
    code, _, err = cli("sample", "--actor", pair_file, "-o", out, "--checkpoint", ckpt, "--samples", "2",
                       "--steps", "4", "--seed", "7", "--quiet")
    assert code == 0, err
    clip = load_pair(out)
    src = load_pair(pair_file)
    assert clip.reactor_samples.shape == (2, 20, 52, 3)
    assert np.array_equal(clip.reactor, clip.reactor_samples[0])
    assert np.array_equal(clip.actor, src.actor)
    assert np.array_equal(clip.extras["reactor_reference"], src.reactor)
    rec = clip.meta["history"][-1]
    assert rec["verb"] == "sample" and rec["seed"] == 7 and rec["sampler"] == "ddim" and rec["steps"] == 4
    assert rec["checkpoint"] == str(ckpt) and rec["guidance"] == "all"  # the default: spatial and contact
    assert rec["touch"] == "predicted" and isinstance(rec["touch_pairs"], list)
    assert rec["placement"] == "predicted" and rec["placement_gamma"] == 0.3  # the default placement guidance
    # the same seed gives the same file contents
    out2 = tmp_path / "out2.npz"
    assert cli("sample", "--actor", pair_file, "-o", out2, "--checkpoint", ckpt, "--samples", "2",
               "--steps", "4", "--seed", "7", "--quiet")[0] == 0
    assert np.array_equal(load_pair(out2).reactor_samples, clip.reactor_samples)
    # without placement guidance the reaction differs, and the record says so
    out3 = tmp_path / "out3.npz"
    assert cli("sample", "--actor", pair_file, "-o", out3, "--checkpoint", ckpt, "--samples", "2",
               "--steps", "4", "--seed", "7", "--placement", "none", "--quiet")[0] == 0
    plain = load_pair(out3)
    assert plain.meta["history"][-1]["placement"] == "none"
    assert not np.array_equal(plain.reactor_samples, clip.reactor_samples)


def test_cli_sample_editing(cli, tmp_path, pair_file, ckpt):
    out = tmp_path / "out.npz"
    code, _, err = cli("sample", "--actor", pair_file, "-o", out, "--checkpoint", ckpt, "--steps", "3",
                       "--keyframes", "0,19", "--control-joints", "left_wrist", "--quiet")
    assert code == 0, err
    got, src = load_pair(out).reactor, load_pair(pair_file).reactor
    assert np.array_equal(got[[0, 19]], src[[0, 19]])
    assert np.array_equal(got[:, SMPLH52.index("left_wrist")], src[:, SMPLH52.index("left_wrist")])


def _bad_run(cli, out, *argv):
    code, _, err = cli("sample", "-o", out, "--quiet", *argv)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), err
    assert "Traceback" not in err
    assert not out.exists()
    return lines[0]


def test_cli_sample_bad_input(cli, tmp_path, pair_file, ckpt):
    out = tmp_path / "out.npz"
    body = toy_clip(20, SMPLH22)
    odd = Skeleton.from_names("odd", ("extra",) + SMPLH22.joint_names[1:], SMPLH22.parents)
    other = save_pair(body.replace(skeleton=odd), tmp_path / "odd.npz")
    assert "'odd' (22 joints) does not match the checkpoint's 'smplh52'" in _bad_run(
        cli, out, "--actor", other, "--checkpoint", ckpt)
    short = save_pair(toy_clip(5), tmp_path / "short.npz")
    assert "shorter than the model's window of 8" in _bad_run(cli, out, "--actor", short, "--checkpoint", ckpt)
    nan = tmp_path / "nan.npz"
    arrays = dict(np.load(pair_file))
    arrays["actor"] = arrays["actor"].copy()
    arrays["actor"][2, 3, 0] = np.nan
    np.savez(nan, **arrays)
    assert "NaN" in _bad_run(cli, out, "--actor", nan, "--checkpoint", ckpt)
    assert "no checkpoint" in _bad_run(cli, out, "--actor", pair_file, "--checkpoint", tmp_path / "none")
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "config.json").write_text((ckpt / "config.json").read_text())
    (broken / "model.safetensors").write_bytes(b"not a tensor file")
    assert "safetensors" in _bad_run(cli, out, "--actor", pair_file, "--checkpoint", broken)
    (broken / "config.json").write_text(json.dumps({"format": "other"}))
    assert "format" in _bad_run(cli, out, "--actor", pair_file, "--checkpoint", broken)
    actor_only = save_pair(toy_clip(20).replace(reactor=None), tmp_path / "actor_only.npz")
    assert "reactor" in _bad_run(cli, out, "--actor", actor_only, "--checkpoint", ckpt, "--keyframes", "0")
    assert "no joint 'wrist'" in _bad_run(cli, out, "--actor", pair_file, "--checkpoint", ckpt,
                                         "--control-joints", "wrist")
    assert "outside" in _bad_run(cli, out, "--actor", pair_file, "--checkpoint", ckpt, "--keyframes", "25")
    out.write_bytes(b"x")
    code, _, err = cli("sample", "--actor", pair_file, "-o", out, "--checkpoint", ckpt, "--quiet")
    assert code == 2 and "already exists" in err and out.read_bytes() == b"x"


@pytest.mark.parametrize("window_frame", [False, True])
def test_each_window_continues_the_last_through_known_overlap_frames(window_frame, monkeypatch):
    """Windows after the first get the frames already synthesized as known keyframes (Eq. D.2), carried
    into their own normalized frame, and return them unchanged: the world-frame clip has no seam."""
    import remos_sim.sampling as sampling
    from remos_sim.motion.normalize import denormalize

    calls = []
    real = sampling.sample

    def spy(denoiser, shape, schedule, config, **kw):
        out = real(denoiser, shape, schedule, config, **kw)
        calls.append((kw.get("known"), out))
        return out

    monkeypatch.setattr(sampling, "sample", spy)
    m = toy_model(window_frame=window_frame)
    N, overlap = 20, 3
    actor = toy_clip(N).actor
    actor[:, :, 0] += np.linspace(0.0, 0.6, N)[:, None]  # the actor walks, so window frames differ
    starts = window_plan(N, W, overlap)  # [0, 5, 10, 12]
    synthesize(actor, m, SampleConfig(steps=3, overlap=overlap, windows="chain"))
    body_calls = calls[: len(starts)]
    bidx = m.body_idx

    def world_body(k, z):  # (S, W, J_B, 3) standardized body of window k -> world [m]
        f = normalize(torch.as_tensor(actor[starts[k] : starts[k] + W]), None, SMPLH52, face=True,
                      window_frame=window_frame)
        x = torch.zeros(z.shape[0], W, SMPLH52.num_joints, 3)
        x[:, :, bidx] = m.destandardize(z, "body")
        return denormalize(x, f.root_w, SMPLH52, f.yaw)[:, :, bidx]

    assert body_calls[0][0] is None
    for k in range(1, len(starts)):
        known, out = body_calls[k]
        shared = starts[k - 1] + W - starts[k]  # frames shared with the previous window
        frames_known = known.mask[0, :, 0, 0]
        assert frames_known[:shared].all() and not frames_known[shared:].any()
        assert torch.equal(out[:, :shared], known.values[:, :shared])  # the sampler returns them exactly
        prev = world_body(k - 1, body_calls[k - 1][1])[:, W - shared:]
        torch.testing.assert_close(world_body(k, out)[:, :shared], prev, atol=1e-5, rtol=0)  # float32 transforms


def test_synthesize_restores_the_training_mode():
    m = toy_model().train()
    synthesize(toy_clip(8).actor, m, SampleConfig(steps=2))
    assert m.training


def test_body_only_actor_is_lifted_onto_a_hand_checkpoint(cli, tmp_path, ckpt):
    """A body-only smplh22 actor (e.g. the CMU pair) samples with a smplh52 checkpoint: the fingers are
    the model's mean pose at the actor's wrists and the hand stage is skipped, as for body-only data."""
    body = save_pair(toy_clip(20, SMPLH22).replace(body_only=True), tmp_path / "body.npz")
    out = tmp_path / "out.npz"
    code, _, err = cli("sample", "--actor", body, "-o", out, "--checkpoint", ckpt, "--quiet", "--steps", "2")
    assert code == 0, err
    res = load_pair(out)
    assert res.skeleton.name == "smplh52" and res.body_only
    np.testing.assert_allclose(res.actor[:, :22], load_pair(body).actor, atol=1e-6)


def test_fused_windows_of_one_window_sample_as_chained(model):
    actor = toy_clip(W).actor
    chained = synthesize(actor, model, SampleConfig(steps=4, samples=2, windows="chain"), seed=3)
    fused = synthesize(actor, model, SampleConfig(steps=4, samples=2, windows="fuse"), seed=3)
    np.testing.assert_allclose(fused, chained, atol=1e-5)  # the same draws; float32 frame round trips


@pytest.mark.parametrize("window_frame", [False, True])
def test_fused_windows_return_a_reactor_every_window_agrees_on(window_frame, monkeypatch):
    """An oracle denoiser predicts the true reactor in each window's own frame: fusing the windows
    (to the world frame, averaged, back) must return it, across windows whose frames differ."""
    m = toy_model(SMPLH22, window_frame=window_frame)
    N = 20
    clip = toy_clip(N, SMPLH22)
    actor = clip.actor.copy()
    actor[:, :, 0] += np.linspace(0.0, 0.6, N)[:, None]  # the actor walks, so window frames differ
    actor = rotate_z(actor, 0.2)
    truth = clip.reactor
    starts = window_plan(N, W, 3)
    windows = {}
    for s in starts:
        f = normalize(actor[s : s + W], truth[s : s + W], SMPLH22, face=True, window_frame=window_frame)
        windows[s] = (m.standardize(torch.as_tensor(f.actor)), m.standardize(torch.as_tensor(f.reactor), "body"))

    def encode(stage, actor_z):
        return actor_z

    def oracle(zt, t, cond, memory=None):
        """Each batch row's true reactor, its window known by the row's actor memory (the fused sampler passes
        every window in one batch)."""
        rows = [next(r for a, r in windows.values() if torch.allclose(a, mem, atol=1e-6)) for mem in memory]
        return torch.stack(rows).clone()

    monkeypatch.setattr(m, "encode_actor", encode)
    monkeypatch.setattr(m, "denoise_body", oracle)
    out = synthesize(actor, m, SampleConfig(steps=3, samples=2, overlap=3, windows="fuse"))
    np.testing.assert_allclose(out, np.broadcast_to(truth, out.shape), atol=1e-5)


@pytest.mark.parametrize("window, overlap", [(20, 10), (40, 15)])
def test_fused_windows_hand_over_without_a_jolt(window, overlap):
    """Two windows that place the reactor D apart, fused with fade_weights: over their shared frames the
    weights sum to 1 and the blend moves monotonically from one to the other; the fade starts and ends at
    rest (raised cosine), so over the default 10 shared frames (or more) the blend's largest second difference
    is at most half a linear fade's D / (overlap + 1) (a linear fade turns a disagreement into a jolt at
    both ends of the shared frames)."""
    from remos_sim.sampling import fade_weights

    w = fade_weights(window, overlap).double().numpy()
    stride = window - overlap
    frames = window + stride
    weights = np.zeros((2, frames))
    weights[0, :window], weights[1, stride:] = w, w
    shared = slice(stride, window)
    np.testing.assert_allclose(weights[:, shared].sum(0), 1.0, atol=1e-6)
    blend = weights[1] / weights.sum(0)  # the position, window 0 at 0 and window 1 at D = 1
    assert np.all(np.diff(blend) >= -1e-12)
    np.testing.assert_allclose(blend[:stride], 0.0, atol=1e-12)
    np.testing.assert_allclose(blend[window:], 1.0, atol=1e-12)
    assert np.abs(np.diff(blend, 2)).max() <= 0.5 / (overlap + 1)
