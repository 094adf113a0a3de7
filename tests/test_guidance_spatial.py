"""The paper's spatial guidance (Sec. 3.4): which hands it pairs, its gradient, and that it lowers G."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_nn_poses import moving_person

from remos_sim.guidance import GuidanceContext, GuidanceTerm, SpatialGuidance
from remos_sim.motion.normalize import normalize, to_normalized
from remos_sim.nn import DenoiserConfig, ModelConfig, build_model
from remos_sim.sampling import SampleConfig, synthesize
from remos_sim.skeleton import SMPLH52

JB = 22


def _ctx(actor_n: torch.Tensor) -> GuidanceContext:
    B, W = actor_n.shape[:2]
    return GuidanceContext(actor=actor_n, root_w=torch.zeros(B, W, 3, dtype=actor_n.dtype), skeleton=SMPLH52,
                           start=0, fps=20.0)


def _pair(y: float, N: int = 6):
    n = normalize(moving_person(N), moving_person(N, y=y, face_back=True, phase=0.3), SMPLH52)
    return torch.as_tensor(n.actor, dtype=torch.float64)[None], torch.as_tensor(n.reactor, dtype=torch.float64)[None]


def test_is_a_guidance_term():
    assert isinstance(SpatialGuidance(), GuidanceTerm)
    assert SpatialGuidance().gamma == 1e-3


def test_no_interaction_no_pull():
    actor, reactor = _pair(1.5)
    g = SpatialGuidance()
    assert float(g.objective(reactor[..., :JB, :], _ctx(actor), torch.zeros(1))) == 0.0


def test_pairs_facing_hands():
    actor, reactor = _pair(0.2)
    active, partner = SpatialGuidance().pairs(reactor[..., :JB, :], actor, SMPLH52)
    assert active.all()
    # face to face: the reactor's left hand meets the actor's right hand and vice versa
    assert torch.equal(partner[..., 0], torch.ones_like(partner[..., 0]))
    assert torch.equal(partner[..., 1], torch.zeros_like(partner[..., 1]))


@pytest.mark.parametrize("depth", [1, 2])
def test_gradient_matches_finite_differences(depth):
    actor, reactor = _pair(0.2)
    g = SpatialGuidance(depth=depth)
    ctx = _ctx(actor)
    x = reactor[..., :JB, :].clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(g.objective(x, ctx, torch.zeros(1)), x)
    h = 1e-6
    fd = torch.zeros_like(x)
    for n, j, c in [(0, 20, 0), (2, 21, 1), (3, 18, 2), (5, 19, 0), (1, 0, 0)]:
        e = torch.zeros_like(x)
        e[0, n, j, c] = h
        with torch.no_grad():
            fd[0, n, j, c] = (g.objective(x + e, ctx, None) - g.objective(x - e, ctx, None)) / (2 * h)
        assert float(grad[0, n, j, c]) == pytest.approx(float(fd[0, n, j, c]), abs=1e-7)
    assert float(grad[0, 1, 0].abs().sum()) == 0.0  # the pelvis is not an arm joint


def test_eq11_step_lowers_g():
    actor, reactor = _pair(0.2)
    g = SpatialGuidance(gamma=0.01)
    ctx = _ctx(actor)
    x = reactor[..., :JB, :].clone().requires_grad_(True)
    G0 = g.objective(x, ctx, None)
    (grad,) = torch.autograd.grad(G0, x)
    assert float(g.objective(x.detach() - g.gamma * grad, ctx, None)) < float(G0.detach())


def test_sampling_with_spatial_guidance_lowers_g():
    torch.manual_seed(0)
    N = 8  # one window
    actor_w = moving_person(N)
    reactor_w = moving_person(N, y=0.2, face_back=True, phase=0.3)
    n = normalize(actor_w, reactor_w, SMPLH52, face=True)  # the model's frame (face_actor)
    tiny = DenoiserConfig(d_model=32, layers=1, heads=2)
    model = build_model(ModelConfig.for_skeleton(SMPLH52, window=8, body=tiny, hands=tiny)).eval()
    model.set_standardization(torch.as_tensor(n.reactor.mean(0)), torch.full((52, 3), 0.05))
    cfg = SampleConfig(steps=10, samples=4)
    term = SpatialGuidance(gamma=0.02)

    def G(out_w: np.ndarray) -> float:
        x = torch.as_tensor(to_normalized(out_w, n, SMPLH52), dtype=torch.float64)[..., :JB, :]
        a = torch.as_tensor(n.actor, dtype=torch.float64)[None].expand(x.shape[0], N, 52, 3)
        return float(term.objective(x, _ctx(a), None))

    plain = synthesize(actor_w, model, cfg, seed=0)
    guided = synthesize(actor_w, model, cfg, seed=0, guidance=[term])
    assert G(plain) > 0
    assert G(guided) < 0.95 * G(plain)
