"""The contact-feedback guidance term: it separates interpenetrating pairs (with and without MuJoCo in
the loop), zero weights sample exactly as unguided, each term lowers its own objective, and the
simulation runs at the steps of its schedule."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from remos_sim.errors import InputError
from remos_sim.guidance import GuidanceContext
from remos_sim.guidance import capsule_terms as ct
from remos_sim.guidance.contact import (
    WEIGHT_NAMES,
    ContactFeedback,
    ContactGuidance,
    ContactGuidanceConfig,
    contact_terms,
)
from remos_sim.motion.normalize import normalize
from remos_sim.skeleton import SMPLH22, SMPLH52, body_skeleton

ZERO = {f"w_{k}": 0.0 for k in WEIGHT_NAMES}


def _standing(W: int = 8, seed: int = 0) -> np.ndarray:
    """(W, 22, 3) a plausible standing/walking person (smplh22), feet on the ground, walking along +x."""
    rest = np.array([
        [0.0, 0.0, 0.95], [0.0, 0.09, 0.88], [0.0, -0.09, 0.88], [0.0, 0.0, 1.05], [0.0, 0.1, 0.5],
        [0.0, -0.1, 0.5], [0.0, 0.0, 1.18], [-0.02, 0.1, 0.09], [-0.02, -0.1, 0.09], [0.0, 0.0, 1.3],
        [0.1, 0.1, 0.03], [0.1, -0.1, 0.03], [0.0, 0.0, 1.5], [0.0, 0.08, 1.42], [0.0, -0.08, 1.42],
        [0.02, 0.0, 1.62], [0.0, 0.18, 1.42], [0.0, -0.18, 1.42], [0.0, 0.2, 1.15], [0.0, -0.2, 1.15],
        [0.05, 0.2, 0.9], [0.05, -0.2, 0.9],
    ])  # fmt: skip
    rng = np.random.default_rng(seed)
    frames = rest[None] + np.linspace(0, 0.3, W)[:, None, None] * np.array([1.0, 0.0, 0.0])
    frames = frames + rng.normal(scale=0.005, size=frames.shape)
    return frames.astype(np.float32)


def _context(actor_w: np.ndarray, reactor_w: np.ndarray, skeleton=SMPLH22, fps: float = 20.0):
    """The guidance context of one window and the normalized reactor (1, W, J, 3)."""
    n = normalize(actor_w, reactor_w, skeleton)
    ctx = GuidanceContext(actor=torch.as_tensor(n.actor)[None], root_w=torch.as_tensor(n.root_w)[None],
                          skeleton=skeleton, start=0, fps=fps)
    return ctx, torch.as_tensor(n.reactor)[None].clone()


def _penetration(x_n: torch.Tensor, ctx: GuidanceContext) -> float:
    """Summed inter-person penetration depth [m] of a normalized reactor (B, W, J_B, 3)."""
    sk = body_skeleton(ctx.skeleton)
    caps = ct.TorchCapsules.from_skeleton(sk)
    J = sk.num_joints
    root = ctx.root_w[..., None, :].double()
    a = ctx.actor[..., :J, :].double() + root
    r = x_n.double() + root
    return float(ct.penetration(*caps.endpoints(a), caps.radius, *caps.endpoints(r), caps.radius).sum())


def _guide(term: ContactGuidance, x: torch.Tensor, ctx, steps) -> torch.Tensor:
    """Eq. 11 at each step t of `steps`, as the sampler's hook applies it."""
    from remos_sim.diffusion import GradientGuidance

    for t in steps:
        hook = GradientGuidance(gamma=term.gamma, objective=lambda z, tt: term.objective(z, ctx, tt))
        x = hook(x, torch.tensor([t]))
    return x


@pytest.mark.parametrize("backend", ["warp", "torch"])
def test_interpenetrating_pair_is_separated_kinematic(backend):
    actor = _standing()
    reactor = actor + np.array([0.1, 0.04, 0.0], dtype=np.float32)  # a copy standing inside the actor
    ctx, x = _context(actor, reactor)
    before = _penetration(x, ctx)
    assert before > 1.0  # deep: many capsule pairs overlap by centimetres at every frame
    term = ContactGuidance(ContactGuidanceConfig(simulate=False, backend=backend))
    out = _guide(term, x, ctx, range(150, -1, -10))
    after = _penetration(out, ctx)
    assert after < 0.02 * before
    # The reactor is moved, not teleported: mean displacement about the overlap it had to undo.
    shift = float((out - x).norm(dim=-1).mean())
    assert 0.02 < shift < 0.3


def test_interpenetrating_pair_is_separated_with_mujoco_in_the_loop():
    actor = _standing(W=6)
    reactor = actor + np.array([0.12, 0.0, 0.0], dtype=np.float32)
    ctx, x = _context(actor, reactor)
    before = _penetration(x, ctx)
    term = ContactGuidance(ContactGuidanceConfig(sim_at=(100, 20), threads=1))
    out = _guide(term, x, ctx, range(150, -1, -10))
    assert term.sim_calls == 2  # once at each step of the schedule
    assert _penetration(out, ctx) < 0.1 * before  # measured: 6.4 % left (4.7 % with ground_rigid=False)


def test_simulated_statistics_name_the_overlapping_pairs():
    actor = _standing(W=6)
    reactor = actor + np.array([0.15, 0.0, 0.0], dtype=np.float32)
    aw, rw = (torch.as_tensor(v, dtype=torch.float64)[None] for v in (actor, reactor))
    term = ContactGuidance(ContactGuidanceConfig(threads=1))
    fb = term.simulate(rw, aw, SMPLH22, fps=20.0, t=5)
    assert fb.simulated and fb.reactor_sim_w.shape == rw.shape and fb.residual.shape == (1, 6)
    assert (fb.pair_weight > 0).any()
    # Pairs the simulation reports in contact are (nearly) touching kinematically too: the names map
    # onto the same capsule table.
    caps = ct.TorchCapsules.from_skeleton(SMPLH22)
    eb = caps.endpoints(fb.reactor_sim_w)
    sd = ct.pair_signed_distance(*caps.endpoints(aw), caps.radius, *eb, caps.radius)
    assert float(sd[fb.pair_weight > 0].median()) < 0.05
    # The standing reactor's soles carry it (pushed by the actor, it steps): each foot is reported on
    # the floor, at most frames (measured: 9 of 12).
    assert fb.foot_contact.shape == (1, 6, 2) and bool(fb.foot_contact.any(dim=1).all())
    assert float(fb.foot_contact.double().mean()) > 0.5


def test_a_foot_the_simulation_plants_is_locked_in_place():
    # a walk lifted 5 cm: kinematically no foot is on the ground, so nothing skates; the statistics of a
    # simulation that planted both feet make the sliding feet count: each is pulled to its mean place
    actor = _standing()
    reactor = torch.as_tensor(actor + np.array([0.0, 1.0, 0.05], dtype=np.float32), dtype=torch.float64)[None]
    aw = torch.as_tensor(actor, dtype=torch.float64)[None]
    term = ContactGuidance(ContactGuidanceConfig(simulate=False))
    assert float(term.terms(reactor, aw, SMPLH22)["skating"]) == 0.0
    B, W = 1, actor.shape[0]
    fb = ContactFeedback(pair_weight=torch.zeros(B, W, 23, 23, dtype=torch.float64),
                         hand_contact=torch.zeros(B, W, 2, dtype=bool), residual=torch.zeros(B, W),
                         reactor_sim_w=reactor, valid=torch.ones(B, W, dtype=bool), t=0, simulated=True,
                         foot_contact=torch.ones(B, W, 2, dtype=bool))
    feet = reactor[0][:, [7, 8, 10, 11], :2]  # ankles and feet
    foot = 0.5 * (feet[:, :2] + feet[:, 2:])  # (W, 2, 2): per foot, the mean of ankle and toe
    expect = 0.5 * float(((foot - foot.mean(0)) ** 2).sum())  # one contact run per foot: the whole window
    assert expect > 1e-3
    assert float(term.terms(reactor, aw, SMPLH22, fb)["skating"]) == pytest.approx(expect, rel=1e-9)


def test_zero_weights_sample_exactly_as_unguided():
    from remos_sim.nn import DenoiserConfig, ModelConfig, build_model
    from remos_sim.sampling import SampleConfig, synthesize

    tiny = DenoiserConfig(d_model=16, layers=1, heads=2, ff_mult=2)
    torch.manual_seed(0)
    model = build_model(ModelConfig.for_skeleton(SMPLH22, window=8, body=tiny, hands=tiny)).eval()
    actor = _standing(W=10)
    n = normalize(actor, actor + np.float32(0.1), SMPLH22)
    # A model whose mean reaction stands inside the actor: unguided samples interpenetrate.
    model.set_standardization(torch.as_tensor(n.reactor.mean(0)), torch.full((22, 3), 0.02))
    cfg = SampleConfig(steps=8, overlap=2)
    base = synthesize(actor, model, cfg, seed=3)
    zero_cfg = ContactGuidanceConfig(simulate=False, **ZERO)
    assert contact_terms(zero_cfg) == []
    assert np.array_equal(synthesize(actor, model, cfg, seed=3, guidance=contact_terms(zero_cfg)), base)
    # A zero-weight term in the loop anyway has an exactly zero gradient.
    ctx, x = _context(actor[:8], base[0, :8])
    x = x.requires_grad_(True)
    (g,) = torch.autograd.grad(ContactGuidance(zero_cfg).objective(x, ctx, torch.tensor([0])), x)
    assert torch.count_nonzero(g) == 0
    # And with weights the same sampler separates the pair.
    guided = synthesize(actor, model, cfg, seed=3,
                        guidance=contact_terms(ContactGuidanceConfig(simulate=False, start_t=499)))
    pen = [_penetration(_context(actor, s[0])[1], _context(actor, s[0])[0]) for s in (base, guided)]
    assert pen[0] > 0.5 and pen[1] < 0.2 * pen[0]


def _rich_setup():
    """A pair with every term non-zero: overlap, a hand reaching, a sunk foot, a floating frame, sliding."""
    actor = _standing(W=8, seed=1)
    reactor = actor + np.array([0.2, 0.02, 0.0], dtype=np.float32)
    # The right hand 4 cm off the actor's chest: the mask expects contact, there is none.
    reactor[:, 21] = actor[:, 9] + np.array([0.22, -0.05, 0.0], dtype=np.float32)
    reactor[2:4, :, 2] -= 0.03  # sunk into the ground
    reactor[6, :, 2] += 0.05  # floating
    reactor[:, [8, 11], 0] += np.linspace(0, 0.1, 8, dtype=np.float32)[:, None]  # right foot sliding
    return actor, reactor


TERMS = ["penetration", "hand_pull", "ground", "floating", "skating", "projection", "bones"]


@pytest.mark.parametrize("term_name", TERMS)
def test_each_term_lowers_its_own_objective(term_name):
    actor, reactor = _rich_setup()
    ctx, x = _context(actor, reactor)
    default = getattr(ContactGuidanceConfig(), f"w_{term_name}")
    weights = dict(ZERO, **{f"w_{term_name}": default})
    term = ContactGuidance(ContactGuidanceConfig(simulate=False, **weights))
    sk = body_skeleton(ctx.skeleton)
    root = ctx.root_w[..., None, :]
    actor_w = ctx.actor + root
    feedback = None
    if term_name == "projection":  # a simulated pose 5 cm lower that needed 300 N of residual force
        feedback = ContactFeedback(
            pair_weight=torch.zeros(1, 8, 23, 23, dtype=torch.float64),
            hand_contact=torch.zeros(1, 8, 2, dtype=bool),
            residual=torch.full((1, 8), 300.0), reactor_sim_w=(x + root) - torch.tensor([0.0, 0.0, 0.05]),
            valid=torch.ones(1, 8, dtype=bool), t=0, simulated=True,
        )

    def G(z):
        return term.energy(z + root, actor_w, sk, feedback)

    z = x.double().requires_grad_(True)
    g0 = G(z)
    assert float(g0.detach()) > 0, term_name
    (grad,) = torch.autograd.grad(g0, z)
    for gamma in (1.0, 0.3, 0.1):  # Eq. 11 steps at the default weight and smaller lower G (no overshoot)
        assert float(G(z.detach() - gamma * grad)) < float(g0.detach()), (term_name, gamma)


def test_weights_scale_the_step_as_documented():
    """A half squared violation: its gradient is the violation, so gamma * w = 1 removes a lone overlap."""
    actor, reactor = _rich_setup()
    ctx, x = _context(actor, reactor)
    root = ctx.root_w[..., None, :]
    term = ContactGuidance(ContactGuidanceConfig(simulate=False, **dict(ZERO, w_floating=1.0)))
    z = x.double().requires_grad_(True)
    G = term.energy(z + root, ctx.actor + root, SMPLH22)
    (grad,) = torch.autograd.grad(G, z)
    caps = ct.TorchCapsules.from_skeleton(SMPLH22)
    x1 = (z - grad).detach() + root
    e0, e1 = caps.endpoints(x1)
    soles = term.reference_soles(ctx.actor + root, SMPLH22)
    _, flt = ct.ground_terms(*ct.ground_geometry(e0, e1, caps.radius, x1, soles))
    _, flt0 = ct.ground_terms(*ct.ground_geometry(*caps.endpoints(z.detach() + root), caps.radius,
                                                  z.detach() + root, soles))
    assert float(flt0[0, 6]) > 0.04  # the 5 cm floating frame floats (on the soles) ...
    assert float(flt[0, 6]) < 2e-3  # ... and lands within 2 mm of the tolerance after one step


def test_simulation_follows_the_schedule_and_resets_per_run():
    actor = _standing(W=4)
    ctx, x = _context(actor, actor + np.float32(0.5))
    calls = []

    from remos_sim.physics.tracker import track_arrays

    def simulator(a, r, sk, fps):
        calls.append(len(a))
        return track_arrays([a, r], sk, fps)

    cfg = ContactGuidanceConfig(start_t=200, sim_at=(120, 30), threads=1)
    term = ContactGuidance(cfg, simulator=simulator)
    ddim = [499, 400, 300, 200, 150, 100, 50, 0]  # sim at 100 (first <= 120) and 0 (first <= 30)
    for t in ddim:
        term.objective(x.clone().requires_grad_(True), ctx, torch.tensor([t]))
    assert len(calls) == 2 and calls[0] == 4
    for t in ddim:  # a second sampling run over the same window simulates afresh
        term.objective(x.clone().requires_grad_(True), ctx, torch.tensor([t]))
    assert len(calls) == 4


def test_config_checks_and_body_skeleton():
    with pytest.raises(InputError, match="w_penetration"):
        ContactGuidanceConfig(w_penetration=-1.0)
    with pytest.raises(InputError, match="backend"):
        ContactGuidanceConfig(backend="jax")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="sim_at"):
        ContactGuidanceConfig(sim_at=(-3,))
    assert ContactGuidanceConfig(sim_at=(5, 40, 5)).sim_at == (40, 5)
    assert not ContactGuidanceConfig(gamma=0.0).active
    assert body_skeleton(SMPLH52) is SMPLH22 and body_skeleton(SMPLH22) is SMPLH22
    assert dataclasses.replace(ContactGuidanceConfig(), w_skating=0.0).w_skating == 0.0


def test_cmu_window_contact_guidance(cmu_pair, tmp_path, cli):
    """On the real CMU pair (hand shake): guidance keeps the reactor near its capture (no drift) while
    the inter-person penetration does not grow."""
    out = tmp_path / "pair.npz"
    code, _, err = cli("convert", *cmu_pair, "-o", out, "--fps", "20")
    assert code == 0, err
    from remos_sim.motion.clip import load_pair

    clip = load_pair(out)
    s = 24
    ctx, x = _context(clip.actor[s:s + 12], clip.reactor[s:s + 12], clip.skeleton)
    term = ContactGuidance(ContactGuidanceConfig(sim_at=(20,), threads=1))
    before = _penetration(x, ctx)
    y = _guide(term, x, ctx, range(150, -1, -25))
    assert _penetration(y, ctx) <= before + 1e-6
    assert float((y - x).norm(dim=-1).mean()) < 0.03  # [m]: a real capture needs little correction


def _with_fingers(body: np.ndarray, reach: float) -> np.ndarray:
    """(W, 52, 3): smplh22 body joints with straight fingers `reach` [m] along x from each wrist."""
    from remos_sim.skeleton import FINGERS

    full = np.zeros((body.shape[0], SMPLH52.num_joints, 3), np.float32)
    full[:, :22] = body
    for side, sign in ((0, 1.0), (1, -1.0)):
        w = body[:, SMPLH52.wrists[side]]
        for k, f in enumerate(FINGERS):
            for seg in (1, 2, 3):
                j = SMPLH52.index(f"{'left' if side == 0 else 'right'}_{f}{seg}")
                off = [reach * seg / 3, sign * 0.01 * (k - 2), -0.01 * seg]
                full[:, j] = w + np.array(off, np.float32)
    return full


def _fingers_in_chest(W: int):
    """An smplh52 pair whose reactor's right-hand fingers reach 12 cm into the actor's chest."""
    actor22 = _standing(W=W)
    actor = _with_fingers(actor22, 0.03)
    reactor_body = actor22 + np.array([0.3, 0.0, 0.0], np.float32)
    reactor_body[:, 21] = actor22[:, 9] + np.array([0.2, -0.02, 0.0], np.float32)
    return actor, _with_fingers(reactor_body, -0.12)


def _finger_penetration(actor_w: np.ndarray, reactor_w: np.ndarray) -> float:
    """Summed penetration depth [m] of the reactor's finger capsules into the actor (world joints)."""
    caps = ct.TorchCapsules.from_skeleton(SMPLH52)
    a, r = torch.as_tensor(actor_w, dtype=torch.float64), torch.as_tensor(reactor_w, dtype=torch.float64)
    sd = ct.pair_signed_distance(*caps.endpoints(a), caps.radius, *caps.endpoints(r), caps.radius)
    fingers = [i for i, p in enumerate(caps.part) if p == "finger"]
    return float(torch.relu(-sd[..., fingers]).sum())


class _HandsOnly:
    """The contact term on the hand stage alone (its body objective is switched off)."""

    name = "contact-hands"

    def __init__(self, term: ContactGuidance) -> None:
        self.term, self.gamma = term, term.gamma

    def objective(self, reactor_body, ctx, t):
        return 0.0 * reactor_body.sum()

    def hand_objective(self, reactor_hands, reactor_body, ctx, t):
        return self.term.hand_objective(reactor_hands, reactor_body, ctx, t)


def test_sampler_applies_the_hand_objective_to_the_finger_stage():
    """`synthesize` hands terms with a hand_objective to the hand stage: the fingers it samples into the
    actor come out, the body stays the unguided one; zero weights change nothing (bit for bit)."""
    from remos_sim.nn import DenoiserConfig, ModelConfig, build_model
    from remos_sim.sampling import SampleConfig, synthesize

    actor, reactor = _fingers_in_chest(W=8)
    tiny = DenoiserConfig(d_model=16, layers=1, heads=2, ff_mult=2)
    torch.manual_seed(0)
    model = build_model(ModelConfig.for_skeleton(SMPLH52, window=6, body=tiny, hands=tiny)).eval()
    n = normalize(actor, reactor, SMPLH52)  # a model whose mean reaction has its fingers in the actor
    model.set_standardization(torch.as_tensor(n.reactor.mean(0)), torch.full((52, 3), 0.005))
    cfg = SampleConfig(steps=6, overlap=2)
    base = synthesize(actor, model, cfg, seed=1)
    assert np.array_equal(synthesize(actor, model, cfg, seed=1, guidance=contact_terms(
        ContactGuidanceConfig(simulate=False, start_t=499, **ZERO))), base)
    guided = synthesize(actor, model, cfg, seed=1, guidance=[_HandsOnly(ContactGuidance(
        ContactGuidanceConfig(simulate=False, start_t=499)))])
    # The body: the unguided one up to float32 rounding (the body hook round-trips standardization).
    assert np.abs(guided[:, :, :22] - base[:, :, :22]).max() < 1e-5
    before, after = _finger_penetration(actor, base[0]), _finger_penetration(actor, guided[0])
    assert before > 0.05 and after < 0.5 * before


def test_hand_objective_moves_fingers_out_of_the_partner_and_leaves_the_body():
    """The hand stage (smplh52): fingers pushed into the actor's chest come out; body joints keep still."""
    actor, reactor = _fingers_in_chest(W=6)
    ctx, x = _context(actor, reactor, SMPLH52)
    hands, body = x[..., 22:, :], x[..., :22, :]
    caps = ct.TorchCapsules.from_skeleton(SMPLH52)

    def finger_pen(h):
        from remos_sim.motion.normalize import fingers_from_wrist

        root = ctx.root_w[..., None, :].double()
        r = fingers_from_wrist(torch.cat([body, h], -2).double(), SMPLH52) + root
        a = fingers_from_wrist(ctx.actor.double(), SMPLH52) + root
        sd = ct.pair_signed_distance(*caps.endpoints(a), caps.radius, *caps.endpoints(r), caps.radius)
        fingers = [i for i, p in enumerate(caps.part) if p == "finger"]
        return float(torch.relu(-sd[..., fingers]).sum())

    term = ContactGuidance(ContactGuidanceConfig(simulate=False))
    before = finger_pen(hands)
    assert before > 0.05
    h = hands.clone()
    for t in range(150, -1, -10):
        z = h.clone().requires_grad_(True)
        zb = body.clone().requires_grad_(True)
        g_h, g_b = torch.autograd.grad(term.hand_objective(z, zb, ctx, torch.tensor([t])), (z, zb),
                                       allow_unused=True)
        assert g_b is None or torch.count_nonzero(g_b) == 0  # the body is held fixed
        h = h - term.gamma * g_h
    assert finger_pen(h) < 0.1 * before


def _tiny_checkpoint_and_pair(tmp_path):
    """A tiny smplh22 checkpoint whose mean reaction stands inside the actor, and a pair file."""
    from remos_sim.motion.clip import PairClip, save_pair
    from remos_sim.nn import DenoiserConfig, ModelConfig, build_model, save_model

    tiny = DenoiserConfig(d_model=16, layers=1, heads=2, ff_mult=2)
    torch.manual_seed(0)
    model = build_model(ModelConfig.for_skeleton(SMPLH22, window=8, body=tiny, hands=tiny))
    actor = _standing(W=12)
    n = normalize(actor, actor + np.float32(0.1), SMPLH22)
    model.set_standardization(torch.as_tensor(n.reactor.mean(0)), torch.full((22, 3), 0.02))
    ckpt = save_model(tmp_path / "ckpt", model.eval())
    pair = tmp_path / "pair.npz"
    save_pair(PairClip(actor=actor, skeleton=SMPLH22, fps=20.0, body_only=True, reactor=actor + 0.3), pair)
    return ckpt, pair


def test_sample_verb_with_contact_guidance(tmp_path, cli):
    ckpt, pair = _tiny_checkpoint_and_pair(tmp_path)
    from remos_sim.motion.clip import load_pair

    outs = {}
    for mode, extra in (("none", ()), ("contact", ("--contact-no-sim",)), ("all", ("--contact-sim-at", "5"))):
        out = tmp_path / f"{mode}.npz"
        code, _, err = cli("sample", "--actor", pair, "-o", out, "--checkpoint", ckpt, "--steps", "6",
                           "--guidance", mode, "--placement", "none", "--quiet", *extra)  # contact alone
        assert code == 0, err
        outs[mode] = load_pair(out)
    pen = {}
    for mode, clip in outs.items():
        ctx, x = _context(clip.actor, clip.reactor)
        pen[mode] = _penetration(x, ctx)
    assert pen["contact"] < 0.3 * pen["none"] and pen["all"] < 0.3 * pen["none"]
    rec = outs["all"].meta["history"][-1]
    assert rec["guidance"] == "all" and rec["contact_guidance"]["sim_at"] == [5]


def test_sample_verb_rejects_bad_contact_options(tmp_path, cli):
    ckpt, pair = _tiny_checkpoint_and_pair(tmp_path)
    out = tmp_path / "out.npz"
    for bad in (("--contact-weights", "bogus=1"), ("--contact-weights", "penetration"),
                ("--contact-weights", "skating=-1"), ("--contact-sim-at", "a,b"), ("--contact-smooth", "-1"),
                ("--contact-smooth", "nan")):
        code, _, err = cli("sample", "--actor", pair, "-o", out, "--checkpoint", ckpt,
                           "--guidance", "contact", "--quiet", *bad)
        assert code == 2, (bad, err)
        assert err.startswith("error:") and err.count("\n") == 1 and "Traceback" not in err
        assert not out.exists()


def test_inner_steps_land_on_the_descended_estimate():
    actor, reactor = _rich_setup()
    ctx, x = _context(actor, reactor)
    term = ContactGuidance(ContactGuidanceConfig(simulate=False, inner_steps=3))
    root = ctx.root_w[..., None, :]
    out = _guide(term, x, ctx, [0])
    target = term.descend(x + root, ctx.actor + root, SMPLH22) - root
    torch.testing.assert_close(out, target.to(out.dtype), atol=1e-5, rtol=0)
    G = lambda z: float(term.energy(z.double() + root, ctx.actor + root, SMPLH22))  # noqa: E731
    one = _guide(ContactGuidance(ContactGuidanceConfig(simulate=False)), x, ctx, [0])
    assert G(out) < G(one) < G(x)


def test_temporal_precondition_is_the_h1_solve():
    """(I + lambda L)^-1 g along the frames (L: the path Laplacian, free ends), against a float64 solve;
    a constant passes unchanged, the result is a descent direction, lambda = 0 is the plain gradient."""
    from remos_sim.guidance.contact import temporal_precondition

    rng = np.random.default_rng(0)
    g = torch.as_tensor(rng.normal(size=(2, 9, 4, 3)))
    lap = np.diag(np.r_[1.0, np.full(7, 2.0), 1.0]) - np.eye(9, k=1) - np.eye(9, k=-1)
    ref = np.linalg.solve(np.eye(9) + 3.0 * lap, g.numpy().transpose(1, 0, 2, 3).reshape(9, -1))
    ref = ref.reshape(9, 2, 4, 3).transpose(1, 0, 2, 3)
    np.testing.assert_allclose(temporal_precondition(g, 3.0).numpy(), ref, atol=1e-12, rtol=0)
    const = torch.ones(1, 9, 4, 3, dtype=torch.float64) * torch.tensor([1.0, -2.0, 0.5], dtype=torch.float64)
    torch.testing.assert_close(temporal_precondition(const, 3.0), const, atol=1e-12, rtol=0)
    assert float((g * temporal_precondition(g, 3.0)).sum()) > 0
    assert temporal_precondition(g, 0.0) is g


def test_smoothing_adds_no_frame_to_frame_jitter():
    """The simulation's residual force changes from frame to frame (here: 1000 N at every other frame,
    none between); the plain Eq. 11 step pulls those frames alone toward the simulated pose (5 cm
    lower) and leaves a zigzag the tracker cannot follow; the smoothed step moves the frames together."""
    actor = _standing(W=12)
    ctx, x = _context(actor, actor + np.float32([0.0, 0.8, 0.0]))
    root = ctx.root_w[..., None, :]
    reactor_w = (x + root).double()
    W = reactor_w.shape[1]
    residual = torch.zeros(1, W, dtype=torch.float64)
    residual[:, ::2] = 1000.0
    fb = ContactFeedback(pair_weight=torch.zeros(1, W, 23, 23, dtype=torch.float64),
                         hand_contact=torch.zeros(1, W, 2, dtype=bool), residual=residual,
                         reactor_sim_w=reactor_w - torch.tensor([0.0, 0.0, 0.05], dtype=torch.float64),
                         valid=torch.ones(1, W, dtype=bool), t=0, simulated=True)

    step = {}
    for smooth in (0.0, 4.0):
        term = ContactGuidance(ContactGuidanceConfig(smooth=smooth, **dict(ZERO, w_projection=0.3)))
        step[smooth] = (term.descend(reactor_w, ctx.actor + root, SMPLH22, fb, steps=1) - reactor_w)[0, :, 0, 2]

    def zigzag(h):  # the mean second difference of the step's root height [m]
        return float((h[2:] - 2 * h[1:-1] + h[:-2]).abs().mean())

    assert zigzag(step[0.0]) == pytest.approx(2 * 0.3 * 0.05, rel=1e-6)  # 1.5 cm down at every other frame
    assert zigzag(step[4.0]) < 0.1 * zigzag(step[0.0])
    assert float(step[4.0].mean()) == pytest.approx(float(step[0.0].mean()), rel=0.05)  # the same pull on average


def _echo_simulator(calls):
    """A stand-in for MuJoCo: the humanoids follow their input exactly but needed 1000 N of residual
    force (so the projection term pulls toward the simulated pose), no contacts."""
    from remos_sim.physics.contacts import empty_record

    class Result:
        def __init__(self, a, r):
            self.input_positions = self.sim_positions = np.stack([a, r])
            self.residual_wrench = np.zeros((2, len(a), 6))
            self.residual_wrench[..., 0] = 1000.0
            self.contacts, self.unstable_frame = empty_record(), -1

    def simulate(a, r, sk, fps):
        calls.append(len(a))
        return Result(a, r)

    return simulate


def _tiny_body_model(window: int, face_actor: bool):
    from remos_sim.nn import DenoiserConfig, ModelConfig, build_model

    tiny = DenoiserConfig(d_model=16, layers=1, heads=2, ff_mult=2)
    torch.manual_seed(0)
    cfg = ModelConfig.for_skeleton(SMPLH22, window=window, body=tiny, hands=tiny, face_actor=face_actor)
    return build_model(cfg).eval()


def test_fused_sampling_simulates_the_whole_clip_and_chained_each_window():
    from remos_sim.sampling import SampleConfig, synthesize, window_plan

    actor = _standing(W=14)
    model = _tiny_body_model(window=6, face_actor=False)
    cfg = ContactGuidanceConfig(start_t=499, sim_at=(300, 100))
    for windows, expect in (("fuse", [14, 14] * 2), ("chain", [6, 6] * 2 * 3)):
        calls: list[int] = []
        term = ContactGuidance(cfg, simulator=_echo_simulator(calls))
        synthesize(actor, model, SampleConfig(steps=5, samples=2, overlap=2, windows=windows), guidance=[term])
        assert calls == expect, windows  # 2 samples x 2 steps: the whole clip / x 3 windows of 6 frames
    assert len(window_plan(14, 6, 2)) == 3


def test_clip_statistics_come_back_in_each_window_frame():
    """Fused sampling, a model that turns each window to the actor's facing: a simulation that returns
    the estimate it was given leaves nothing for the projection term to pull (the simulated pose is
    turned into the window's frame; without the turn, it would pull the sample around by 60 degrees).
    Simulated at the last step, so that the statistics are those of the estimate they act on."""
    from remos_sim.motion.normalize import rotate_z
    from remos_sim.sampling import SampleConfig, synthesize

    actor = rotate_z(_standing(W=6), np.float32(np.pi / 3))
    model = _tiny_body_model(window=6, face_actor=True)
    scfg = SampleConfig(steps=5, samples=1, windows="fuse")
    base = synthesize(actor, model, scfg, seed=3)
    calls: list[int] = []
    term = ContactGuidance(ContactGuidanceConfig(start_t=0, sim_at=(0,), **dict(ZERO, w_projection=0.3)),
                           simulator=_echo_simulator(calls))
    guided = synthesize(actor, model, scfg, seed=3, guidance=[term])
    assert calls == [6]
    assert np.abs(guided - base).max() < 1e-4
