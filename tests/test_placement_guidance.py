"""The placement predictor (nn/placement.py) and the placement guidance (guidance/placement.py)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from remos_sim.errors import CheckpointError, InputError
from remos_sim.guidance import GuidanceContext, guidance_terms
from remos_sim.guidance.placement import PlacementGuidance, PlacementPlan
from remos_sim.motion.normalize import facing_yaw, rotate_z, smoothed_heading
from remos_sim.nn.placement import (
    PlacementConfig,
    PlacementNet,
    PlacementPredictor,
    actor_heading,
    default_placement_dir,
    heading_offsets,
    load_placement,
    placement_features,
    save_placement,
)
from remos_sim.skeleton import body_skeleton
from remos_sim.synth import SynthConfig, generate_clip


@pytest.fixture(scope="module")
def handshake():
    return generate_clip("handshake", 12345, SynthConfig(seconds=4, setup="real"))


def _rigid(x, yaw, shift):
    return rotate_z(np.asarray(x, np.float64), yaw) + np.asarray(shift, np.float64)


def test_smoothed_heading_is_facing_yaw_over_its_window_and_turns_with_the_body(handshake):
    """Each frame's heading is facing_yaw of the frames within the half window (1e-9 rad); a turn of the body
    about Z by 1.1 rad turns every heading by 1.1 rad."""
    x, sk = handshake.actor.astype(np.float64), handshake.skeleton
    h = smoothed_heading(x, sk, 10)
    for n in (0, 5, 40, len(x) - 1):
        want = facing_yaw(x[max(0, n - 10) : n + 11], sk)
        assert abs(np.angle(np.exp(1j * (h[n] - want)))) < 1e-9
    turned = smoothed_heading(_rigid(x, 1.1, (2.0, -1.0, 0.0)), sk, 10)
    np.testing.assert_allclose(np.angle(np.exp(1j * (turned - h - 1.1))), 0.0, atol=1e-9)


def test_a_plan_from_the_real_offsets_puts_the_target_on_the_real_root_and_moves_with_the_pair(handshake):
    """heading_offsets and PlacementPlan.from_offsets are inverse (1e-9 m), and the offsets do not change under
    a rigid move of the pair (1e-9 m)."""
    a, r, sk = handshake.actor.astype(np.float64), handshake.reactor.astype(np.float64), handshake.skeleton
    h = actor_heading(a, sk, handshake.fps)
    off = heading_offsets(a, r, h)
    plan = PlacementPlan.from_offsets(a[:, 0], h, off, np.full_like(off, 0.1))
    np.testing.assert_allclose(plan.target_w, r[:, 0, :2], atol=1e-9)
    ma, mr = _rigid(a, -2.0, (3.0, 4.0, 0.0)), _rigid(r, -2.0, (3.0, 4.0, 0.0))
    np.testing.assert_allclose(heading_offsets(ma, mr, actor_heading(ma, sk, handshake.fps)), off, atol=1e-9)


def test_a_plan_refuses_bad_values():
    with pytest.raises(InputError, match="placement plan"):
        PlacementPlan(np.zeros((4, 2)), np.zeros(4), np.zeros((4, 2)))  # zero spread
    with pytest.raises(InputError, match="placement plan"):
        PlacementPlan(np.zeros((4, 2)), np.zeros(3), np.ones((4, 2)))


def _window(handshake, yaw=None):
    """A (1, W, J_B, 3) float64 normalized reactor body, its context (actor root on the floor at the origin of
    every frame, as window_frame sampling puts it) and the real world's reactor roots (W, 2)."""
    sk = body_skeleton(handshake.skeleton)
    W = 20
    a = torch.as_tensor(handshake.actor[:W, : sk.num_joints], dtype=torch.float64)
    r = torch.as_tensor(handshake.reactor[:W, : sk.num_joints], dtype=torch.float64)
    origin = a[:1, 0].clone()
    origin[:, 2] = 0.0
    if yaw is not None:
        a, r = (rotate_z(x[None], torch.tensor(-yaw, dtype=torch.float64))[0] for x in (a, r))
        origin = rotate_z(origin[None, :, None], torch.tensor(-yaw, dtype=torch.float64))[0, :, 0]
    root_w = origin.expand(W, 3)
    ctx = GuidanceContext(actor=(a - root_w[:, None])[None], root_w=root_w[None], skeleton=handshake.skeleton,
                          start=0, fps=handshake.fps,
                          yaw=None if yaw is None else torch.tensor(yaw, dtype=torch.float64))
    return (r - root_w[:, None])[None], ctx


def test_the_guidance_pulls_only_past_the_spread_and_moves_the_whole_body(handshake):
    """Targets 0.5 m ahead of the real reactor's root (in the actor's heading frame), spread 0.2 m: the energy
    is 1/2 J 0.3^2 per frame, every joint's gradient is the same horizontal vector (a rigid step) of length
    0.3 m along that direction (1e-9), and the energy and gradient are the same in a window frame turned by any
    yaw (the term's world is the real one turned by -yaw)."""
    a, r, sk = handshake.actor.astype(np.float64), handshake.reactor.astype(np.float64), handshake.skeleton
    h = actor_heading(a, sk, handshake.fps)
    off = heading_offsets(a, r, h) + np.array([0.5, 0.0])
    plan = PlacementPlan.from_offsets(a[:, 0], h, off, np.full_like(off, 0.2))
    term = PlacementGuidance(plan=plan)
    x, ctx = _window(handshake)
    J, W = x.shape[-2], x.shape[-3]
    z = x.clone().requires_grad_(True)
    g = term.objective(z, ctx, torch.zeros(1))
    assert abs(g.item() - 0.5 * J * W * 0.3**2) < 1e-9
    (grad,) = torch.autograd.grad(g, z)
    np.testing.assert_allclose(grad[..., 2].numpy(), 0.0, atol=1e-12)
    step = grad[0, :, :, :2].numpy()
    np.testing.assert_allclose(step, np.broadcast_to(step[:, :1], step.shape), atol=1e-9)
    forward = np.stack([np.cos(h[:W]), np.sin(h[:W])], 1)
    np.testing.assert_allclose(step[:, 0], -0.3 * forward, atol=1e-9)  # minus the gradient: toward the target
    xt, ctxt = _window(handshake, yaw=0.8)
    zt = xt.clone().requires_grad_(True)
    gt = term.objective(zt, ctxt, torch.zeros(1))
    assert abs(gt.item() - g.item()) < 1e-9
    (gradt,) = torch.autograd.grad(gt, zt)
    np.testing.assert_allclose(rotate_z(gradt, torch.tensor(0.8, dtype=torch.float64)).numpy(), grad.numpy(),
                               atol=1e-9)
    inside = PlacementGuidance(plan=PlacementPlan.from_offsets(a[:, 0], h, off, np.full_like(off, 0.6)))
    assert float(inside.objective(x, ctx, torch.zeros(1))) == 0.0


def test_the_guidance_energy_matches_finite_differences_of_a_rigid_move(handshake):
    """d G / d(shift of every joint) by central differences (float64, step 1e-6 m) equals J times the summed
    per-joint gradient / J, i.e. the autograd gradient summed over the joints of each frame (1e-6)."""
    a, r, sk = handshake.actor.astype(np.float64), handshake.reactor.astype(np.float64), handshake.skeleton
    h = actor_heading(a, sk, handshake.fps)
    off = heading_offsets(a, r, h) + np.array([0.3, -0.4])
    term = PlacementGuidance(plan=PlacementPlan.from_offsets(a[:, 0], h, off, np.full_like(off, 0.1)))
    x, ctx = _window(handshake)
    z = x.clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(term.objective(z, ctx, torch.zeros(1)), z)
    n, e = 7, 1e-6
    for axis in (0, 1):
        dx = torch.zeros_like(x)
        dx[0, n, :, axis] = e
        fd = (term.objective(x + dx, ctx, torch.zeros(1)) - term.objective(x - dx, ctx, torch.zeros(1))) / (2 * e)
        assert abs(fd.item() - float(grad[0, n, :, axis].sum())) < 1e-6


def test_placement_predictor_round_trip_and_rigid_moves(tmp_path, handshake):
    """Saved and loaded, the predictor predicts the same; a rigid move of the actor leaves its offsets and
    spreads unchanged (1e-4 m); a missing folder is a CheckpointError."""
    torch.manual_seed(0)
    sk = handshake.skeleton
    net = PlacementNet(PlacementConfig(num_features=placement_features(handshake.actor[:2], sk).shape[1], d=16,
                                       layers=2))
    save_placement(tmp_path / "p", net, meta={"note": "test"})
    a, b = PlacementPredictor(net), load_placement(tmp_path / "p")
    m, s = a.predict(handshake.actor, sk, handshake.fps)
    mb, sb = b.predict(handshake.actor, sk, handshake.fps)
    np.testing.assert_array_equal(m, mb)
    np.testing.assert_array_equal(s, sb)
    assert m.shape == s.shape == (handshake.num_frames, 2) and (s >= net.cfg.min_spread).all()
    mm, sm = a.predict(_rigid(handshake.actor, 2.5, (-3.0, 1.0, 0.0)), sk, handshake.fps)
    np.testing.assert_allclose(mm, m, atol=1e-4)
    np.testing.assert_allclose(sm, s, atol=1e-4)
    with pytest.raises(CheckpointError, match="placement predictor"):
        load_placement(tmp_path / "missing")


def test_the_shipped_placement_predictor_places_handshake_reactors():
    """On six generated handshakes (seeds no training clip has), the shipped predictor's mean places the reactor's
    root within 0.45 m of the real one's on average over the clips' frames (measured 0.23 m), and the real offset
    lies within two spreads at 90 % of the (frame, axis) values (measured 98 %): where the start of an approach
    is uncertain, the spread says so."""
    pred = load_placement(default_placement_dir())
    errs, inside = [], []
    for seed in (12345, 1, 2, 3, 4, 5):
        c = generate_clip("handshake", seed, SynthConfig(seconds=4, setup="real"))
        mean, spread = pred.predict(c.actor, c.skeleton, c.fps)
        true = heading_offsets(c.actor, c.reactor, actor_heading(c.actor, c.skeleton, c.fps))
        errs.append(np.linalg.norm(mean - true, axis=-1).mean())
        inside.append((np.abs(mean - true) <= 2 * spread).mean())
    assert np.mean(errs) < 0.45, errs
    assert np.mean(inside) >= 0.9, inside


def test_guidance_terms_add_the_placement_term_to_any_choice(handshake):
    plan = PlacementPlan(handshake.reactor[:, 0, :2], np.zeros(handshake.num_frames),
                         np.full((handshake.num_frames, 2), 0.1))
    for kind in ("none", "spatial"):
        terms = guidance_terms(kind, mask_threshold=0.2, placement=plan)
        assert [t.name for t in terms][:1] == ["placement"]
    assert guidance_terms("none", mask_threshold=0.2) == []


def test_train_placement_learns_where_the_reactor_stands():
    """200 steps on 6 generated clips bring the predicted offsets of those clips to less than 0.6 times an
    untrained network's error; mirrored examples are included (their offsets' left component flips)."""
    from remos_sim.train.placement import _examples, train_placement

    clips = [generate_clip(f, s, SynthConfig(seconds=4, setup="real")) for f in ("handshake", "push", "dance")
             for s in (1, 2)]
    ex = _examples(clips[:1])
    np.testing.assert_allclose(ex[1][1][:, 1], -ex[0][1][:, 1], atol=1e-6)
    np.testing.assert_allclose(ex[1][1][:, 0], ex[0][1][:, 0], atol=1e-6)

    def error(net):
        pred = PlacementPredictor(net)
        e = []
        for c in clips:
            mean, _ = pred.predict(c.actor, c.skeleton, c.fps)
            e.append(np.linalg.norm(mean - heading_offsets(c.actor, c.reactor, actor_heading(c.actor, c.skeleton,
                                                                                            c.fps)), axis=-1).mean())
        return float(np.mean(e))

    before, _ = train_placement(clips, steps=1, batch=4, posture=None)
    after, stats = train_placement(clips, steps=200, batch=8, posture=None)
    assert np.isfinite(stats["final_loss"])
    assert error(after) < 0.6 * error(before), (error(after), error(before))


def test_placement_features_ignore_the_skeletons_hip_and_collar_convention(handshake):
    """The CMU conversion's hip joints stand 30 % wider than the generator's and its collars at the midline: moving
    the hips apart symmetrically and the collars onto the spine leaves placement_features unchanged (1e-6), where
    touch_features change."""
    from remos_sim.nn.touch import touch_features

    sk = handshake.skeleton
    x = handshake.actor.astype(np.float64).copy()
    names = sk.joint_names
    lh, rh = names.index("left_hip"), names.index("right_hip")
    mid = 0.5 * (x[:, lh] + x[:, rh])
    x[:, lh], x[:, rh] = mid + 1.3 * (x[:, lh] - mid), mid + 1.3 * (x[:, rh] - mid)
    for side in ("left_collar", "right_collar"):
        x[:, names.index(side)] = x[:, names.index("spine3")]
    np.testing.assert_allclose(placement_features(x, sk), placement_features(handshake.actor, sk), atol=1e-6)
    assert np.abs(touch_features(x, sk) - touch_features(handshake.actor, sk)).max() > 0.01


def test_the_placement_defaults_are_one():
    """The command line and EvalConfig (which import no torch) state the placement defaults of the guidance and
    the sampler: the same scale, the same plan sources, and the command line's default gamma is that scale."""
    import argparse

    from remos_sim.cli import _common
    from remos_sim.eval.evaluate import EvalConfig
    from remos_sim.guidance.placement import PLACEMENT_GAMMA
    from remos_sim.sampling import PLACEMENT_SOURCES

    assert _common.PLACEMENT_GAMMA == EvalConfig.placement_gamma == PLACEMENT_GAMMA
    plan = PlacementPlan(np.zeros((1, 2)), np.zeros(1), np.ones((1, 2)))
    assert PlacementGuidance(plan=plan).gamma == PLACEMENT_GAMMA
    assert _common.PLACEMENT_SOURCES == PLACEMENT_SOURCES
    p = argparse.ArgumentParser()
    _common.add_guidance_arguments(p)
    args = p.parse_args([])
    assert args.placement == EvalConfig.placement == "predicted" and args.placement_gamma == PLACEMENT_GAMMA
