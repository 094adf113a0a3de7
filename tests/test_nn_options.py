"""The model options beyond the paper (issue 20): adaptive-layer-norm conditioning, positions in every
attention, the actor's context around each window; and the shipped checkpoint, which uses none of them,
samples exactly as before they existed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from test_nn_poses import moving_person

from remos_sim.motion.normalize import fingers_to_wrist, normalize, rotate_z
from remos_sim.nn import DenoiserConfig, ModelConfig, build_model, load_model
from remos_sim.nn.attention import rotary
from remos_sim.nn.checkpoint import SHIPPED_CHECKPOINT
from remos_sim.nn.context import context_frames, context_in_window, context_offsets
from remos_sim.nn.denoiser import StageDenoiser
from remos_sim.sampling import SampleConfig, synthesize
from remos_sim.skeleton import SMPLH52

GOLDEN = Path(__file__).parent / "golden" / "shipped_sample.npz"
W = 8


def options_model(*, context: int = 8, conditioning: str = "adaln", positions: str = "rope", seed: int = 0):
    """A small untrained model with the new options; modulation weights made non-zero (as after training)."""
    torch.manual_seed(seed)
    stage = DenoiserConfig(d_model=32, layers=2, heads=2, conditioning=conditioning, positions=positions)
    m = build_model(ModelConfig.for_skeleton(SMPLH52, window=W, body=stage, hands=stage, window_frame=True,
                                             context=context, context_stride=2))
    g = torch.Generator().manual_seed(seed + 1)
    with torch.no_grad():
        for name, p in m.named_parameters():
            if "mod." in name or "context_outside" in name:
                p.copy_(torch.randn(p.shape, generator=g) * 0.1)
    actor = moving_person(40)
    n = normalize(actor, moving_person(40, y=0.6, face_back=True), SMPLH52, face=True, window_frame=True)
    m.set_standardization(torch.as_tensor(n.reactor.reshape(-1, 52, 3).mean(0)), torch.full((52, 3), 0.1))
    return m.eval()


def _first_attention_weights(stage: StageDenoiser, z_t, t, actor) -> torch.Tensor:
    """(B, heads, L, L) the weights of the first block's self-attention in a forward pass at steps t."""
    seen = {}
    sa = stage.blocks[0].sa
    handle = sa.register_forward_hook(lambda mod, args, out: seen.update(args=args))  # returns None
    try:
        stage(z_t, t, actor)
    finally:
        handle.remove()
    return sa.weights(*seen["args"])


@pytest.mark.parametrize("conditioning", ["add", "adaln"])
def test_the_step_reaches_the_first_attention_only_with_adaln(conditioning):
    torch.manual_seed(0)
    cfg = DenoiserConfig(d_model=32, layers=2, heads=2, conditioning=conditioning)
    stage = StageDenoiser(cfg, 5).eval()
    with torch.no_grad():
        for name, p in stage.named_parameters():
            if "mod." in name:  # as after some training (a new block's modulation is zero)
                p.normal_(0.0, 0.1)
    z_t, actor = torch.randn(2, 4, 5, 3), torch.randn(2, 4, 5, 3)
    w0 = _first_attention_weights(stage, z_t, torch.tensor([0, 0]), actor)
    w1 = _first_attention_weights(stage, z_t, torch.tensor([400, 400]), actor)
    if conditioning == "adaln":
        assert (w1 - w0).abs().max() > 1e-3
    else:  # the paper's step enters after the first block's attentions
        assert torch.equal(w0, w1)


def test_a_new_adaln_block_is_the_unconditioned_block_and_learns_its_modulation():
    torch.manual_seed(1)
    base = DenoiserConfig(d_model=16, layers=1, heads=2)
    ada = StageDenoiser(dataclass_replace(base, conditioning="adaln"), 4).eval()
    add = StageDenoiser(base, 4).eval()
    shared = {k: v for k, v in ada.state_dict().items() if k in add.state_dict()}
    add.load_state_dict({**add.state_dict(), **shared})
    with torch.no_grad():
        add.blocks[0].t_proj.weight.zero_()
        add.blocks[0].t_proj.bias.zero_()
    z_t, actor, t = torch.randn(3, 5, 4, 3), torch.randn(3, 5, 4, 3), torch.tensor([1, 50, 499])
    torch.testing.assert_close(ada(z_t, t, actor), add(z_t, t, actor), atol=1e-6, rtol=0)
    ada.train()
    ada(z_t, t, actor).square().mean().backward()
    assert ada.blocks[0].mod[1].weight.grad.abs().max() > 0  # zero-initialized, not frozen


def dataclass_replace(cfg, **kw):
    import dataclasses

    return dataclasses.replace(cfg, **kw)


def test_rotary_queries_and_keys_depend_on_the_frame_offset_only():
    torch.manual_seed(2)
    q, k = torch.randn(2, 3, 7, 8, dtype=torch.float64), torch.randn(2, 3, 7, 8, dtype=torch.float64)
    f = torch.arange(7, dtype=torch.float64) * 1.5 - 2.0
    logits = rotary(q, f) @ rotary(k, f).transpose(-1, -2)
    shifted = rotary(q, f + 11.0) @ rotary(k, f + 11.0).transpose(-1, -2)
    torch.testing.assert_close(shifted, logits, atol=1e-5, rtol=0)  # float32 angles
    assert not torch.allclose(logits, q @ k.transpose(-1, -2))


def test_context_frames_lie_around_the_window_and_are_clamped_to_the_clip():
    off = context_offsets(20, 40, 4)
    assert off.tolist() == [-40, -36, -32, -28, -24, -20, -16, -12, -8, -4, 23, 27, 31, 35, 39, 43, 47, 51, 55, 59]
    assert off.max() - off.min() + 1 >= 3 * 20  # at least 3 s at 20 fps
    f, inside = context_frames([0, 30], 80, 20, 40, 4)
    assert f.min() == 0 and f.max() == 79
    assert (inside == ((np.array([0, 30])[:, None] + off) >= 0) & ((np.array([0, 30])[:, None] + off) < 80)).all()


def test_context_joins_the_window_in_its_normalized_frame():
    actor = rotate_z(moving_person(30), 0.7) + np.array([2.0, -1.0, 0.0])
    n = normalize(actor[5:13], None, SMPLH52, face=True, window_frame=True)
    ctx = context_in_window(actor[[1, 3, 20]], n, SMPLH52)
    ref = fingers_to_wrist(rotate_z(actor[[1, 3, 20]], -n.yaw) - n.root_w[0], SMPLH52)
    np.testing.assert_allclose(ctx, ref, atol=1e-9)
    # the window's own frames come out as the window's normalized actor
    np.testing.assert_allclose(context_in_window(actor[5:13], n, SMPLH52), n.actor, atol=1e-9)
    # with the paper's per-frame translation the context is translated by the window's first frame
    p = normalize(actor[5:13], None, SMPLH52, face=True)
    np.testing.assert_allclose(context_in_window(actor[5:13], p, SMPLH52)[0], p.actor[0], atol=1e-9)


def test_context_tokens_change_the_output_when_far_actor_frames_change():
    """Chained windows: the first window's reactor (its frames before the next window's) depends on actor
    frames past its end only through the context (frames 8..11 are the first window's context after it)."""
    actor = moving_person(24)
    far = actor.copy()
    far[W:W + 4] = rotate_z(far[W:W + 4], 1.0) + np.array([1.5, 0.0, 0.0])  # moved just after the first window
    cfg = SampleConfig(steps=3, samples=2, overlap=2, windows="chain")
    for context, changes in ((8, True), (0, False)):
        m = options_model(context=context)
        a = synthesize(actor, m, cfg, seed=4, body_only=True)[:, : W - 2]
        b = synthesize(far, m, cfg, seed=4, body_only=True)[:, : W - 2]
        if changes:
            assert np.abs(a - b).max() > 1e-4, np.abs(a - b).max()
        else:
            np.testing.assert_array_equal(a, b)


def test_context_reaches_every_fused_window_and_the_spatial_temporal_variant():
    actor = moving_person(30)
    m = options_model()
    out = synthesize(actor, m, SampleConfig(steps=2, samples=1), seed=1)
    assert out.shape == (1, 30, 52, 3) and np.isfinite(out).all()
    st = DenoiserConfig(d_model=16, layers=1, heads=2, attention="spatial-temporal", positions="rope")
    ms = build_model(ModelConfig.for_skeleton(SMPLH52, window=W, body=st, hands=st, context=4, context_stride=2))
    jb = len(SMPLH52.body_indices)
    z_t, t, a = torch.randn(2, W, jb, 3), torch.tensor([3, 9]), torch.randn(2, W, jb, 3)
    ctx = torch.randn(2, 4, jb, 3)
    inside = torch.ones(2, 4, dtype=torch.bool)
    zb = ms.eval().denoise_body(z_t, t, a, context=(ctx, inside))
    zb2 = ms.denoise_body(z_t, t, a, context=(ctx + 1.0, inside))
    assert zb.shape == (2, W, jb, 3) and (zb - zb2).abs().max() > 1e-4  # every joint's temporal keys hold it
    with pytest.raises(ValueError, match="needs the actor's context"):
        ms.denoise_body(z_t, t, a)


def _rigid(x, yaw, shift):
    return rotate_z(x, np.float32(yaw)) + np.asarray(shift, dtype=np.float32)


@pytest.mark.parametrize("which", ["shipped", "options"])
def test_a_rigid_move_of_the_actor_moves_the_sampled_reactor_by_the_same_move(which):
    """Turned about Z and shifted on the floor, the input moves the sample by the same move (same seed)."""
    if which == "shipped":
        model, _ = load_model(SHIPPED_CHECKPOINT)
        actor = np.load(GOLDEN)["actor_w"][:30]
        body_only = False
    else:
        model, actor, body_only = options_model(), moving_person(30).astype(np.float32), False
    yaw, shift = 2.1, (3.0, -4.5, 0.0)
    cfg = SampleConfig(steps=4, samples=2)
    out = synthesize(actor, model, cfg, seed=9, body_only=body_only)
    moved = synthesize(_rigid(actor, yaw, shift), model, cfg, seed=9, body_only=body_only)
    err = np.abs(moved - _rigid(out, yaw, shift)).max()
    assert err < 1e-4, err  # [m]
    assert np.abs(moved - out).max() > 1.0  # it did move


def test_the_shipped_checkpoint_samples_as_stored():
    """A fixed actor, seed and sampler, the reaction stored when the checkpoint shipped (tests/golden; the
    paper's conditioning, positions and window, so the options leave its sampling as it was). A new shipped
    checkpoint stores its own: ``cd tests && python -c "import test_nn_options as t; t.store_golden()"``."""
    f = np.load(GOLDEN)
    model, _ = load_model(SHIPPED_CHECKPOINT)
    cfg = model.config
    assert (cfg.context, cfg.body.conditioning, cfg.body.positions) == (0, "add", "input")
    out = synthesize(f["actor_w"], model, SampleConfig(steps=5, samples=2), seed=3)
    if str(f["torch"]) == torch.__version__:
        np.testing.assert_array_equal(out, f["reactor_w"])  # bit for bit
    else:  # another torch may round its kernels differently
        np.testing.assert_allclose(out, f["reactor_w"], atol=1e-5, rtol=0)


def test_new_options_round_trip_through_the_config_and_an_old_config_reads_with_todays_defaults():
    m = options_model()
    d = m.config.to_dict()
    assert ModelConfig.from_dict(d) == m.config
    old = {k: v for k, v in d.items() if k not in ("context", "context_stride")}
    old["body"] = {k: v for k, v in d["body"].items() if k not in ("conditioning", "positions")}
    back = ModelConfig.from_dict(old)
    assert (back.context, back.body.conditioning, back.body.positions) == (0, "add", "input")
    from remos_sim.errors import CheckpointError

    with pytest.raises(CheckpointError, match="conditioning"):
        DenoiserConfig(conditioning="film")
    with pytest.raises(CheckpointError, match="even head width"):
        DenoiserConfig(d_model=6, heads=2, positions="rope")
    with pytest.raises(CheckpointError, match="context"):
        ModelConfig.for_skeleton(SMPLH52, context=2, context_stride=4)


def store_golden() -> None:
    """Stores the shipped checkpoint's reaction to the golden actor (when a new checkpoint ships)."""
    f = dict(np.load(GOLDEN))
    model, _ = load_model(SHIPPED_CHECKPOINT)
    f["reactor_w"] = np.asarray(synthesize(f["actor_w"], model, SampleConfig(steps=5, samples=2), seed=3), np.float32)
    f["torch"] = np.asarray(torch.__version__)
    np.savez(GOLDEN, **f)
