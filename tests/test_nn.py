"""The ReMoS network: configuration, attention (CoST-XA, spatial-temporal, H-XA), cascade, checkpoints."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import torch

from remos_sim.errors import CheckpointError, OutputExistsError
from remos_sim.nn import DenoiserConfig, ModelConfig, build_model, interaction_masks, load_model, save_model
from remos_sim.nn.attention import HXA, CoSTXA, SpatialTemporalXA
from remos_sim.skeleton import SMPLH22, SMPLH52

TINY = DenoiserConfig(d_model=32, layers=1, heads=2, ff_mult=2)


def tiny_config(skeleton=SMPLH52, **kw) -> ModelConfig:
    return ModelConfig.for_skeleton(skeleton, window=8, body=kw.pop("body", TINY), hands=TINY, **kw)


def test_config_round_trips_through_json():
    cfg = tiny_config(body=DenoiserConfig(d_model=48, layers=3, heads=4, attention="spatial-temporal"), cascade=True,
                      mask_threshold=0.3)
    back = ModelConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert back == cfg
    assert back.resolve_skeleton() is SMPLH52


def test_config_rejects_bad_values():
    with pytest.raises(CheckpointError, match="unknown keys"):
        ModelConfig.from_dict({**tiny_config().to_dict(), "colour": 1})
    with pytest.raises(CheckpointError, match="multiple of heads"):
        DenoiserConfig(d_model=30, heads=4)
    with pytest.raises(CheckpointError, match="attention"):
        DenoiserConfig(attention="temporal")


def _reference_attention(attn, x, ctx):
    """softmax(Q K^T / sqrt(d_k)) V per head in float64 (Eq. 6), from the module's own weights."""
    d = x.shape[-1]
    h = attn.heads
    W_q, b_q = attn.q.weight.double(), attn.q.bias.double()
    W_kv, b_kv = attn.kv.weight.double(), attn.kv.bias.double()
    q = x.double() @ W_q.T + b_q
    kv = ctx.double() @ W_kv.T + b_kv
    k, v = kv[..., :d], kv[..., d:]
    outs = []
    for i in range(h):
        s = slice(i * d // h, (i + 1) * d // h)
        w = torch.softmax(q[..., s] @ k[..., s].transpose(-1, -2) / (d // h) ** 0.5, dim=-1)
        outs.append(w @ v[..., s])
    return torch.cat(outs, -1) @ attn.out.weight.double().T + attn.out.bias.double()


def test_costxa_matches_eq6_over_all_token_pairs():
    torch.manual_seed(0)
    B, N, J, d = 2, 5, 4, 16
    xa = CoSTXA(d, 4)
    x, mem = torch.randn(B, N, J, d), torch.randn(B, N, J, d)
    ref = _reference_attention(xa.attn, x.reshape(B, N * J, d), mem.reshape(B, N * J, d)).view(B, N, J, d)
    torch.testing.assert_close(xa(x, mem).double(), ref, atol=1e-5, rtol=1e-5)


def _dependence(module, N=5, J=4, d=16):
    """|d out[0, n=1, j=1] / d memory[0, n', j']| summed over channels: (N, J)."""
    torch.manual_seed(1)
    x = torch.randn(1, N, J, d)
    mem = torch.randn(1, N, J, d, requires_grad=True)
    module(x, mem)[0, 1, 1].sum().backward()
    return mem.grad[0].abs().sum(-1)


def test_costxa_couples_every_frame_and_joint_but_spatial_temporal_does_not():
    dep_co = _dependence(CoSTXA(16, 2))
    assert (dep_co > 0).all(), "CoST-XA: a reactor token must see every actor (frame, joint) token"
    dep_st = _dependence(SpatialTemporalXA(16, 2))
    # spatial-then-temporal sees the same frame (any joint) and the same joint (any frame) only
    for n in range(5):
        for j in range(4):
            if n == 1 or j == 1:
                assert dep_st[n, j] > 0
            else:
                assert dep_st[n, j] == 0


def test_hxa_gives_exactly_zero_weight_where_masks_are_off():
    torch.manual_seed(2)
    B, N, J, d = 2, 4, 6, 16
    hxa = HXA(d, 2)
    x, mem = torch.randn(B, N, J, d), torch.randn(B, N, J, d)
    m_r = torch.rand(B, N, J) > 0.4
    m_a = torch.rand(B, N, J) > 0.4
    m_a[1] = False  # batch 1: no actor hand interacts anywhere
    w = hxa.weights(x, mem, m_r, m_a)  # (B, h, Lq, Lk)
    q_on = m_r.reshape(B, -1)[:, None, :, None]
    k_on = m_a.reshape(B, -1)[:, None, None, :]
    assert torch.all(w[~(q_on & k_on).expand_as(w)] == 0)
    rows = w.sum(-1)
    has = (m_r.reshape(B, -1) & m_a.reshape(B, -1).any(-1, keepdim=True))[:, None].expand_as(rows)
    torch.testing.assert_close(rows[has], torch.ones_like(rows[has]))
    assert torch.all(rows[~has] == 0)
    out = hxa(x, mem, m_r, m_a)
    assert torch.all(out.reshape(B, N * J, d)[~m_r.reshape(B, -1) | ~m_a.reshape(B, -1).any(-1, keepdim=True)] == 0)
    # values of masked-off actor tokens do not reach the output at all (bit for bit)
    mem2 = mem.clone()
    mem2[~m_a] = torch.randn(int((~m_a).sum()), d) * 100
    assert torch.equal(hxa(x, mem2, m_r, m_a), out)


def test_hxa_attends_only_for_items_with_an_interacting_pair_and_matches_the_full_attention():
    """Items without an interacting pair are left out of the attention (exactly zero); the others match
    Eq. 7 computed over the whole batch from the attention weights (float64, 1e-12)."""
    torch.manual_seed(3)
    B, N, J, d = 4, 3, 5, 16
    hxa = HXA(d, 2).double()
    x, mem = torch.randn(B, N, J, d, dtype=torch.float64), torch.randn(B, N, J, d, dtype=torch.float64)
    m_r, m_a = torch.rand(B, N, J) > 0.5, torch.rand(B, N, J) > 0.5
    m_a[1] = False  # no actor hand interacts
    m_r[3] = False  # no reactor hand interacts
    bias, rows, active = HXA.active_pairs(m_r, m_a, torch.float64)
    assert active.tolist() == [0, 2] and bias.shape == (2, 1, N * J, N * J)
    out = hxa(x, mem, m_r, m_a)
    assert torch.all(out[[1, 3]] == 0)
    a = hxa.attn
    v = a.kv(mem.reshape(B, -1, d))[..., d:].view(B, -1, 2, d // 2).transpose(1, 2)
    y = (hxa.weights(x, mem, m_r, m_a) @ v).transpose(1, 2).reshape(B, N * J, d)
    ref = a.out(y) * rows[..., None]
    torch.testing.assert_close(out.reshape(B, N * J, d), ref, atol=1e-12, rtol=0)
    none_r = torch.zeros(2, N, J, dtype=torch.bool)
    assert HXA.active_pairs(none_r, m_a[:2])[2].numel() == 0
    assert torch.all(hxa(x[:2], mem[:2], none_r, m_a[:2]) == 0)


@pytest.mark.parametrize("skeleton,kw", [
    (SMPLH52, {}),
    (SMPLH52, {"cascade": False}),
    (SMPLH52, {"body": DenoiserConfig(d_model=32, layers=1, heads=2, attention="spatial-temporal")}),
    (SMPLH22, {}),
])
def test_denoisers_shapes_and_stages(skeleton, kw):
    model = build_model(tiny_config(skeleton, **kw)).eval()
    B, N = 3, 8
    t = torch.tensor([0, 10, 499])
    jb, jh = len(skeleton.body_indices), len(skeleton.hand_indices)
    if model.config.cascade:
        zb = model.denoise_body(torch.randn(B, N, jb, 3), t, torch.randn(B, N, jb, 3))
        assert zb.shape == (B, N, jb, 3) and torch.isfinite(zb).all()
        if skeleton.has_hands:
            m = torch.rand(B, N, jh) > 0.5
            zh = model.denoise_hands(torch.randn(B, N, jh, 3), t, torch.randn(B, N, jh, 3), zb, m, m)
            assert zh.shape == (B, N, jh, 3)
        else:
            assert model.hands is None
    else:
        J = skeleton.num_joints
        assert model.denoise_joint(torch.randn(B, N, J, 3), t, torch.randn(B, N, J, 3)).shape == (B, N, J, 3)
        with pytest.raises(RuntimeError, match="no body stage"):
            model.denoise_body(torch.randn(B, N, jb, 3), t, torch.randn(B, N, jb, 3))


def test_standardization_round_trip_and_parts():
    model = build_model(tiny_config())
    g = torch.Generator().manual_seed(0)
    mean, std = torch.randn(52, 3, generator=g), torch.rand(52, 3, generator=g) + 0.1
    model.set_standardization(mean, std)
    x = torch.randn(2, 8, 52, 3, generator=g)
    torch.testing.assert_close(model.destandardize(model.standardize(x)), x)
    torch.testing.assert_close(model.standardize(x)[..., :22, :], model.standardize(x[..., :22, :], "body"))
    torch.testing.assert_close(model.standardize(x)[..., 22:, :], model.standardize(x[..., 22:, :], "hands"))


def test_interaction_masks_follow_wrist_distance():
    N = 3
    actor = torch.zeros(N, 52, 3)
    reactor = torch.zeros(N, 52, 3) + torch.tensor([0.0, 5.0, 0.0])  # far away
    reactor[1, SMPLH52.wrists[1]] = torch.tensor([0.0, 0.1, 0.0])  # frame 1: reactor's right hand near the actor
    ma, mr = interaction_masks(actor, reactor, SMPLH52, 0.25)
    side = torch.as_tensor(SMPLH52.hand_side)
    assert not ma[0].any() and not mr[0].any() and not mr[2].any()
    assert torch.equal(mr[1], side == 1)
    # the actor's wrists (both at the origin) are 0.1 m from the reactor's right wrist, a body joint
    assert ma[1].all()


@pytest.mark.slow
def test_tiny_model_overfits_tiny_set():
    """Loss (x0 MSE at random t, Eq. 1 noise) falls ten-fold within a minute on 4 windows."""
    from remos_sim.diffusion import NoiseSchedule

    torch.manual_seed(0)
    cfg = tiny_config(SMPLH22)
    model = build_model(cfg).train()
    sched = NoiseSchedule.from_config(cfg)
    tt = torch.linspace(0, 1, 8)[None, :, None, None]
    actor = torch.sin(tt * 3 + torch.randn(4, 1, 22, 3)) + 0.1 * torch.randn(4, 1, 22, 3)
    reactor = torch.roll(actor, 1, dims=2) * 0.8 + 0.3  # a function of the actor
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    g = torch.Generator().manual_seed(1)
    losses = []
    start = time.perf_counter()
    for _ in range(800):
        t = torch.randint(0, cfg.T, (4,), generator=g)
        z_t = sched.q_sample(reactor, t, torch.randn(reactor.shape, generator=g))
        loss = ((model.denoise_body(z_t, t, actor) - reactor) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
        if time.perf_counter() - start > 60:
            break
    first, last = np.mean(losses[:10]), np.mean(losses[-20:])
    assert last < first / 10, f"loss fell from {first:.4f} to {last:.4f} only"


def test_checkpoint_round_trip_is_bit_identical(tmp_path):
    model = build_model(tiny_config()).eval()
    g = torch.Generator().manual_seed(0)
    model.set_standardization(torch.randn(52, 3, generator=g) * 0.1, torch.rand(52, 3, generator=g) + 0.5)
    d = save_model(tmp_path / "ck", model, meta={"steps": 7})
    assert (d / "model.safetensors").is_file() and (d / "config.json").is_file()
    loaded, meta = load_model(d)
    assert meta == {"steps": 7}
    assert loaded.config == model.config
    sd_a, sd_b = model.state_dict(), loaded.state_dict()
    assert all(torch.equal(sd_a[k], sd_b[k]) for k in sd_a)
    with pytest.raises(OutputExistsError):
        save_model(d, model)
    save_model(d, model, overwrite=True)


def test_checkpoint_errors(tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_model(tmp_path / "missing")
    model = build_model(tiny_config())
    d = save_model(tmp_path / "ck", model)
    (d / "model.safetensors").write_bytes(b"\x00garbage" * 10)
    with pytest.raises(CheckpointError, match="safetensors"):
        load_model(d)
    (d / "config.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="JSON"):
        load_model(d)
    # weights of another configuration
    d2 = save_model(tmp_path / "ck2", build_model(tiny_config(body=DenoiserConfig(d_model=16, layers=1, heads=2))))
    (d2 / "config.json").write_text(
        json.dumps({"format": "remos-sim-model/1", "model": tiny_config().to_dict(), "meta": {}})
    )
    with pytest.raises(CheckpointError, match="shape"):
        load_model(d2)


def test_load_model_follows_a_run_directory(tmp_path):
    model = build_model(tiny_config())
    save_model(tmp_path / "run" / "checkpoints" / "step_000010", model, meta={"step": 10})
    (tmp_path / "run" / "last.json").write_text(json.dumps({"step": 10, "dir": "checkpoints/step_000010"}))
    _, meta = load_model(tmp_path / "run")
    assert meta == {"step": 10}
    (tmp_path / "run" / "last.json").write_text("{}")
    with pytest.raises(CheckpointError, match="last checkpoint"):
        load_model(tmp_path / "run")
