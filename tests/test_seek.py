"""Contact seeking: the touch plan, the Gauss-Newton pull, the overlap allowance, and the touch predictor
that says where an interaction calls for touch."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from remos_sim.capsules import body_capsules
from remos_sim.errors import InputError
from remos_sim.guidance import capsule_terms as ct
from remos_sim.guidance.contact import WEIGHT_NAMES, ContactGuidance, ContactGuidanceConfig
from remos_sim.guidance.seek import SeekGroups, TouchPlan, expected_hands, overlap_allowance
from remos_sim.nn.touch import (
    TouchConfig,
    TouchNet,
    TouchPredictor,
    load_touch,
    mirror_pair,
    save_touch,
    touch_features,
    touch_pairs,
    touch_targets,
)
from remos_sim.skeleton import body_skeleton
from remos_sim.synth import SynthConfig, generate_clip

ZERO = {f"w_{k}": 0.0 for k in WEIGHT_NAMES}


@pytest.fixture(scope="module")
def handshake():
    return generate_clip("handshake", 12345, SynthConfig(seconds=4, setup="v4"))  # the clip these were tuned on


def _group_gap(actor_w, reactor_w, skeleton, plan: TouchPlan, k: int = 0) -> np.ndarray:
    """(N,) surface distance [m] between the capsules of plan pair k, per frame (float64)."""
    caps = ct.TorchCapsules.from_skeleton(skeleton)
    g = SeekGroups.build(plan.pairs, body_capsules(skeleton), "cpu")
    a = torch.as_tensor(np.asarray(actor_w), dtype=torch.float64)
    r = torch.as_tensor(np.asarray(reactor_w), dtype=torch.float64)
    sd = ct.pair_signed_distance(*caps.endpoints(a), caps.radius, *caps.endpoints(r), caps.radius)
    return sd[..., g.actor[k], :][..., g.reactor[k]].amin((-1, -2)).numpy()


def test_plan_from_planned_contacts_is_exact(handshake):
    plan = TouchPlan.from_contacts(handshake.meta["contacts"], handshake.num_frames)
    c = handshake.meta["contacts"][0]
    side = c["hand"].split(":")[1]
    assert plan.pairs == (f"reactor:{side}|actor:{side}",)  # listed once for each hand, one pair
    expect = np.zeros(handshake.num_frames)
    for c in handshake.meta["contacts"]:  # each person's hand may have its own interval: the union
        expect[c["start"] : c["end"]] = 1.0
    np.testing.assert_array_equal(plan.weight[:, 0], expect)
    end = int(np.flatnonzero(expect)[-1]) + 1
    np.testing.assert_array_equal(plan.window(end - 2, 5)[:, 0], [1, 1, 0, 0, 0])
    np.testing.assert_array_equal(plan.window(handshake.num_frames - 1, 3)[:, 0], [0, 0, 0])  # past the end
    with pytest.raises(InputError, match="reactor:<part>"):
        TouchPlan(("actor:right_hand|reactor:chest",), np.zeros((3, 1)))


def _moved_away(clip, metres: float, pairs: int | None = None):
    """(actor, reactor, skeleton, plan) over the frames of the clip's first planned pair: the body joints
    (float64, batch 1), the reactor moved `metres` horizontally away from the actor; the plan of the first
    `pairs` pairs (None: all) on those frames."""
    sk = body_skeleton(clip.skeleton)
    J = sk.num_joints
    plan = TouchPlan.from_contacts(clip.meta["contacts"], clip.num_frames)
    on = plan.weight[:, 0] > 0
    actor = torch.as_tensor(clip.actor[None, on, :J], dtype=torch.float64)
    away = torch.tensor([0.0, 0.0, 0.0], dtype=torch.float64)
    away[:2] = torch.as_tensor(clip.reactor[on, 0, :2] - clip.actor[on, 0, :2]).mean(0)
    reactor = torch.as_tensor(clip.reactor[None, on, :J], dtype=torch.float64) + metres * away / away.norm()
    return actor, reactor, sk, TouchPlan(plan.pairs[:pairs], plan.weight[on][:, :pairs])


def _one_step(actor, reactor, sk, plan: TouchPlan, w: float, **config):
    """The reactor after one seek step of weight w alone (no smoothing, the torch terms; `config`: other
    ContactGuidanceConfig fields)."""
    cfg = ContactGuidanceConfig(**{**ZERO, "w_seek": w, "smooth": 0.0, "seek_smooth": 0.0, "simulate": False,
                                   "seek_tol_coarse": 0.0, "backend": "torch", **config})
    g = ContactGuidance(cfg, plan=plan)
    pw = g.plan_window(0, plan.num_frames, "cpu")
    return g._descend(reactor, lambda z: g.energy_parts(z, actor, sk, plan=pw))


def test_seek_step_closes_the_share_w_of_the_gap(handshake):
    """Gauss-Newton: one step of weight w closes the share w of a pair's gap (plain gradient steps
    overshoot past a capsule's child joint); to 2 mm on gaps of 10-20 cm."""
    actor, reactor, sk, sub = _moved_away(handshake, 0.2)
    gap0 = _group_gap(actor, reactor, sk, sub)[0]
    assert gap0.min() > 0.1
    for w in (0.5, 1.0):
        gap1 = _group_gap(actor, _one_step(actor, reactor, sk, sub, w), sk, sub)[0]
        np.testing.assert_allclose(gap1, (1 - w) * gap0, atol=0.002)


def test_seek_step_closes_the_share_w_of_a_chest_gap_by_stepping_in():
    """A push's pair (the actor's hand on the reactor's chest) is met by the reactor stepping in: one step of
    weight w moves every frame's reactor rigidly (horizontally) so that it closes the share w of the gap, as
    a hand's pull does (the rigid translation's Gauss-Newton scale: each joint carries its frame's whole
    gradient), to 2 mm on gaps of 20 cm; the pose within the frame stays."""
    push = generate_clip("push", 2, SynthConfig(seconds=4, setup="v4"))
    actor, reactor, sk, sub = _moved_away(push, 0.3, pairs=1)
    assert sub.pairs[0].startswith("reactor:chest|actor:")
    gap0 = _group_gap(actor, reactor, sk, sub)[0]
    assert gap0.min() > 0.15
    for w in (0.5, 1.0):
        x = _one_step(actor, reactor, sk, sub, w)
        np.testing.assert_allclose(_group_gap(actor, x, sk, sub)[0], (1 - w) * gap0, atol=0.002)
        shift = (x - reactor)[0]  # (F, J, 3): the same horizontal shift of every joint of a frame
        torch.testing.assert_close(shift, shift[:, :1].expand_as(shift), rtol=0, atol=1e-9)
        assert float(shift[..., 2].abs().max()) < 1e-12


def test_guidance_raises_touch_recall_where_hands_miss_by_5cm(handshake):
    """The reference reactor stepped back so that its hand misses the actor's by 5 cm or more in every
    planned frame: six guided steps with the plan (DDIM 10 takes six at t <= seek_start_t = 300) bring
    the hands together in over 90 % of them;
    without a plan (the Eq. 4 mask of the estimate itself) they stay apart."""
    sk = body_skeleton(handshake.skeleton)
    J = sk.num_joints
    plan = TouchPlan.from_contacts(handshake.meta["contacts"], handshake.num_frames)
    on = plan.weight[:, 0] > 0
    actor = torch.as_tensor(handshake.actor[None, :, :J], dtype=torch.float64)
    reactor = torch.as_tensor(handshake.reactor[None, :, :J], dtype=torch.float64)
    d = torch.zeros(3, dtype=torch.float64)
    d[:2] = (reactor[0, on, 0, :2] - actor[0, on, 0, :2]).mean(0)
    d = d / d.norm()
    while _group_gap(actor, reactor, sk, plan)[0][on].min() < 0.05:  # every planned frame >= 5 cm apart
        reactor = reactor + 0.01 * d
    cfg = ContactGuidanceConfig(simulate=False, backend="torch")

    def recall(x) -> float:
        return float((_group_gap(actor, x, sk, plan)[0][on] < 0.01).mean())

    for with_plan, lo, hi in ((True, 0.9, 1.0), (False, 0.0, 0.0)):
        g = ContactGuidance(cfg, plan=plan if with_plan else None)
        pw = g.plan_window(0, handshake.num_frames, "cpu")
        x = g._descend(reactor, lambda z, g=g, pw=pw: g.energy_parts(z, actor, sk, plan=pw), 6)
        assert lo <= recall(x) <= hi, (with_plan, recall(x))


def test_overlap_allowance_spares_only_the_called_for_pair(handshake):
    sk = handshake.skeleton
    caps = body_capsules(sk)
    plan = TouchPlan(("reactor:right_hand|actor:right_hand",), np.array([[1.0], [0.0]], np.float32))
    g = SeekGroups.build(plan.pairs, caps, "cpu")
    w = torch.as_tensor(plan.weight)[None]
    allow = overlap_allowance(w, g, (len(caps), len(caps)), 0.01)  # (1, 2, Ca, Cb)
    ai, ri = g.actor[0], g.reactor[0]
    assert torch.all(allow[0, 0][ai][:, ri] == 0.01) and float(allow[0, 1].abs().sum()) == 0.0
    other = [i for i in range(len(caps)) if i not in set(ai.tolist())]
    assert float(allow[0, 0][other].abs().sum()) == 0.0
    hands = expected_hands(w, g)
    assert hands[0, 0].tolist() == [False, True] and hands[0, 1].tolist() == [False, False]


def test_touch_pairs_mirror_and_targets(handshake):
    pairs = touch_pairs()
    assert len(set(pairs)) == len(pairs) and {mirror_pair(p) for p in pairs} == set(pairs)
    assert all(mirror_pair(mirror_pair(p)) == p for p in pairs)
    y = touch_targets(handshake.meta["contacts"], handshake.num_frames, pairs)
    plan = TouchPlan.from_contacts(handshake.meta["contacts"], handshake.num_frames)
    np.testing.assert_array_equal(y[:, pairs.index(plan.pairs[0])], plan.weight[:, 0])
    assert y.sum() == plan.weight.sum()  # the hand-in-hand contact, listed twice, is one pair


def test_touch_features_ignore_where_the_actor_stands(handshake):
    """A rigid move (turn about Z, shift) of the actor leaves its features unchanged (float32, 1e-4)."""
    a = handshake.actor.astype(np.float64)
    c, s = np.cos(1.1), np.sin(1.1)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    moved = a @ R.T + np.array([2.0, -3.0, 0.0])
    np.testing.assert_allclose(touch_features(moved, handshake.skeleton), touch_features(a, handshake.skeleton),
                               atol=1e-4)


def test_touch_predictor_round_trip(tmp_path, handshake):
    torch.manual_seed(0)
    x = touch_features(handshake.actor, handshake.skeleton)
    net = TouchNet(TouchConfig(pairs=touch_pairs(), num_features=x.shape[1], d=16, layers=2))
    save_touch(tmp_path / "t", net, meta={"note": "test"})
    a, b = TouchPredictor(net), load_touch(tmp_path / "t")
    pa = a.predict(handshake.actor, handshake.skeleton, handshake.fps)
    np.testing.assert_array_equal(pa, b.predict(handshake.actor, handshake.skeleton, handshake.fps))
    assert pa.shape == (handshake.num_frames, len(touch_pairs()))
    # another frame rate is resampled to the network's and back: 30 fps of the same motion
    t30 = np.arange(int(handshake.num_frames * 1.5) - 1) / 30.0
    t20 = np.arange(handshake.num_frames) / 20.0
    flat = handshake.actor.reshape(handshake.num_frames, -1)
    a30 = np.stack([np.interp(t30, t20, flat[:, i]) for i in range(flat.shape[1])], 1).reshape(len(t30), -1, 3)
    p30 = a.predict(a30, handshake.skeleton, 30.0)
    assert p30.shape == (len(t30), len(touch_pairs()))
    np.testing.assert_allclose(p30[::3], pa[: len(p30[::3]) * 2 : 2], atol=0.05)


def test_a_hand_pair_beyond_reach_is_met_by_stepping_in(handshake):
    """A called-for hand pair beyond seek_reach but within seek_approach: the reactor steps in (every joint
    of a frame shifted alike, horizontally), one step of weight w closing the share w of the way to half the
    reach (to 12 mm on steps of up to 43 cm: the Gauss-Newton step is exact to first order, and the hands'
    direction turns as the body moves); it steps no closer than approach_clearance between the trunks; and
    seek_approach 0 leaves it where it is."""
    actor, reactor, sk, sub = _moved_away(handshake, 0.6)
    reach = ContactGuidanceConfig().seek_reach
    gap0 = _group_gap(actor, reactor, sk, sub)[0]
    assert gap0.min() > reach and gap0.max() < ContactGuidanceConfig().seek_approach
    for w in (0.5, 1.0):
        x = _one_step(actor, reactor, sk, sub, w)
        np.testing.assert_allclose(_group_gap(actor, x, sk, sub)[0], gap0 - w * (gap0 - reach / 2), atol=0.012)
        shift = (x - reactor)[0]
        torch.testing.assert_close(shift, shift[:, :1].expand_as(shift), rtol=0, atol=1e-9)
        assert float(shift[..., 2].abs().max()) < 1e-12
    for off in ({"seek_approach": 0.0}, {"approach_clearance": 10.0}):
        torch.testing.assert_close(_one_step(actor, reactor, sk, sub, 1.0, **off), reactor, rtol=0, atol=0)


def test_a_pair_out_of_reach_is_not_pulled(handshake):
    """A touch called for where the estimate is nowhere near it (farther than seek_reach) moves nothing."""
    sk = body_skeleton(handshake.skeleton)
    J = sk.num_joints
    plan = TouchPlan.from_contacts(handshake.meta["contacts"], handshake.num_frames)
    actor = torch.as_tensor(handshake.actor[None, :, :J], dtype=torch.float64)
    reactor = torch.as_tensor(handshake.reactor[None, :, :J], dtype=torch.float64) + torch.tensor([3.0, 0, 0])
    assert _group_gap(actor, reactor, sk, plan)[0].min() > 0.35
    cfg = ContactGuidanceConfig(**{**ZERO, "w_seek": 1.0}, simulate=False, backend="torch")
    g = ContactGuidance(cfg, plan=plan)
    pw = g.plan_window(0, handshake.num_frames, "cpu")
    x = g._descend(reactor, lambda z: g.energy_parts(z, actor, sk, plan=pw))
    torch.testing.assert_close(x, reactor, rtol=0, atol=0)


@pytest.mark.parametrize("kind,steps,expect", [("ddim", 10, (111, 55)), ("ddim", 20, (105, 53)),
                                               ("ddim", 25, (104, 42)), ("ddim", 50, (112, 51)),
                                               ("ddpm", 500, (120, 60))])
def test_the_simulation_runs_where_the_network_still_corrects(kind, steps, expect):
    """With the default sim_at, the steps at which the estimate is simulated (the first step t <= each) for
    each sampler, each followed by at least one more denoising step (README, `sample`)."""
    from remos_sim.diffusion import NoiseSchedule, SamplerConfig, timesteps

    ts = timesteps(NoiseSchedule(), SamplerConfig(kind=kind, steps=steps))
    at = tuple(next(t for t in ts if t <= s) for s in ContactGuidanceConfig().sim_at)
    assert at == expect
    assert all(any(t < a for t in ts) for a in at)


def test_command_line_contact_defaults_are_the_library_defaults():
    """`remos-sim sample`'s --contact-* and --touch defaults build exactly ContactGuidanceConfig() (the help
    texts keep their own copy so that --help imports no torch)."""
    import argparse

    from remos_sim.cli import _common
    from remos_sim.sampling import TOUCH_SOURCES

    p = argparse.ArgumentParser()
    _common.add_guidance_arguments(p)
    args = p.parse_args([])
    assert args.guidance == "all" and args.touch == "predicted"
    assert _common.contact_config(args, 0.25) == ContactGuidanceConfig(mask_threshold=0.25)
    d = ContactGuidanceConfig()
    assert _common.CONTACT_DEFAULTS["weights"] == d.weights
    assert _common.CONTACT_DEFAULTS["seek_start_t"] == d.seek_start_t
    assert _common.TOUCH_SOURCES == TOUCH_SOURCES
