"""The differentiable contact terms: the torch reference against MuJoCo and brute force, the Warp kernels
against the torch reference (values and gradients at 1e-9, float64), gradients against finite differences."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch
from scipy.optimize import minimize_scalar

from remos_sim.capsules import body_capsules
from remos_sim.guidance import capsule_terms as ct
from remos_sim.guidance import warp_kernels as wk
from remos_sim.skeleton import SMPLH22, SMPLH52

TOL = 1e-9  # [m] Warp vs torch, both float64


def _rand_pair(seed: int, skeleton=SMPLH52, B=2, N=4, spread=0.1):
    """Two persons standing around the origin, the second a jittered copy of the first: many overlaps."""
    g = torch.Generator().manual_seed(seed)
    J = skeleton.num_joints
    base = torch.randn(B, N, J, 3, generator=g, dtype=torch.float64) * 0.3 + torch.tensor([0.0, 0.0, 0.9])
    other = base + spread * torch.randn(B, N, J, 3, generator=g, dtype=torch.float64)
    return base, other


def _mj_capsule_distance(p0, p1, r0, q0, q1, r1) -> float:
    """MuJoCo's own signed distance between two capsules given by end points."""
    def fromto(a, b):
        return " ".join(f"{v:.17g}" for v in (*a, *b))

    xml = f"""<mujoco><worldbody>
      <geom type="capsule" fromto="{fromto(p0, p1)}" size="{r0}"/>
      <geom type="capsule" fromto="{fromto(q0, q1)}" size="{r1}"/>
    </worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return mujoco.mj_geomDistance(m, d, 0, 1, 10.0, None)


def test_capsule_distance_matches_mujoco():
    rng = np.random.default_rng(3)
    for _ in range(25):
        p0, p1, q0, q1 = rng.normal(size=(4, 3)) * 0.3
        r0, r1 = rng.uniform(0.02, 0.1, size=2)
        want = _mj_capsule_distance(p0, p1, r0, q0, q1, r1)
        got = ct.pair_signed_distance(*(torch.tensor(v)[None] for v in (p0, p1)), torch.tensor([r0]),
                                      *(torch.tensor(v)[None] for v in (q0, q1)), torch.tensor([r1]))
        # MuJoCo's capsule-capsule distance is analytic where apart; where overlapping it is the
        # depth of its contact, which equals r0 + r1 - axis distance as well.
        assert float(got[0, 0]) == pytest.approx(want, abs=1e-6)


def test_segment_distance_matches_brute_force_including_degenerate_cases():
    rng = np.random.default_rng(0)
    cases = [tuple(rng.normal(size=(4, 3))) for _ in range(20)]
    z = np.zeros(3)
    x = np.array([1.0, 0.0, 0.0])
    y = np.array([0.0, 1.0, 0.0])
    cases += [
        (z, x, y, x + y),  # parallel, overlapping in projection: distance 1
        (z, x, 2 * x + y, 3 * x + y),  # parallel, disjoint in projection: sqrt(2)
        (z, x, 0.5 * x, 0.5 * x + y),  # touching T: 0
        (z, z, y, x + y),  # a point against a segment
        (x, x, y, y),  # two points: sqrt(2)
        (z, x, z + 0.3 * x, z + 0.7 * x),  # collinear, contained: 0
        (z, x, -y + 0.5 * x, y + 0.5 * x),  # crossing axes: 0
    ]
    for p0, p1, q0, q1 in cases:
        d2 = q1 - q0
        e = d2 @ d2

        def f(s, p0=p0, p1=p1, q0=q0, d2=d2, e=e):
            # Distance from p(s) to the second segment, the closest t in closed form: convex in s.
            p = p0 + s * (p1 - p0)
            t = 0.0 if e < 1e-18 else np.clip((p - q0) @ d2 / e, 0, 1)
            return np.linalg.norm(p - (q0 + t * d2))

        brute = minimize_scalar(f, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-12}).fun
        brute = min(brute, f(0.0), f(1.0))
        got = float(ct.segment_distance(*(torch.tensor(v) for v in (p0, p1, q0, q1))))
        assert got == pytest.approx(brute, abs=2e-6), (p0, p1, q0, q1)


@pytest.mark.parametrize("skeleton", [SMPLH52, SMPLH22])
def test_warp_equals_torch_values_and_gradients(skeleton):
    caps = ct.TorchCapsules.from_skeleton(skeleton)
    xa0, xb0 = _rand_pair(1, skeleton)
    w_pair = torch.rand(xa0.shape[0], xa0.shape[1], len(caps), len(caps), dtype=torch.float64,
                        generator=torch.Generator().manual_seed(5))

    def terms(mod):
        xa, xb = xa0.clone().requires_grad_(True), xb0.clone().requires_grad_(True)
        ea0, ea1 = caps.endpoints(xa)
        eb0, eb1 = caps.endpoints(xb)
        r = caps.radius
        sd = mod.pair_signed_distance(ea0, ea1, r, eb0, eb1, r)
        pen1 = mod.penetration(ea0, ea1, r, eb0, eb1, r)
        pen2 = mod.penetration(ea0, ea1, r, eb0, eb1, r, weights=w_pair, power=2.0)
        low = torch.tensor([0.0, 0.0, 0.75], dtype=torch.float64)  # lowered so some capsules touch z = 0
        gpen, flt = mod.ground_terms(eb0 - low, eb1 - low, r)
        gpen2, _ = mod.ground_terms(eb0 - low, eb1 - low, r, power=2.0)
        outs = (sd, pen1, pen2, gpen, flt, gpen2)
        # A scalar mixing every output with distinct weights, to compare gradients at once.
        mix = [torch.linspace(0.5, 1.5, o.numel(), dtype=o.dtype).reshape(o.shape) for o in outs]
        scalar = sum((k + 1.0) * (o * m).sum() for k, (o, m) in enumerate(zip(outs, mix, strict=True)))
        grads = torch.autograd.grad(scalar, (xa, xb))
        return [o.detach() for o in outs], grads

    (out_w, g_w), (out_t, g_t) = terms(wk), terms(ct)
    names = ("sd", "pen1", "pen2", "ground", "floating", "ground2")
    for name, a, b in zip(names, out_w, out_t, strict=True):
        assert a.shape == b.shape, name
        assert a.dtype == torch.float64
        torch.testing.assert_close(a, b, atol=TOL, rtol=0, msg=name)
    # The set-up must exercise each term (non-trivial values).
    assert (out_t[0] < 0).any() and (out_t[0] > 0).any()
    assert out_t[3].sum() > 0 and out_t[5].sum() > 0
    for a, b in zip(g_w, g_t, strict=True):
        assert a.abs().sum() > 0
        torch.testing.assert_close(a, b, atol=TOL, rtol=0)


def test_floating_is_exercised_and_equal():
    caps = ct.TorchCapsules.from_skeleton(SMPLH22)
    xa, _ = _rand_pair(2, SMPLH22)
    xa = xa + torch.tensor([0.0, 0.0, 1.0])  # everyone in the air
    e0, e1 = caps.endpoints(xa)
    pw, fw = wk.ground_terms(e0, e1, caps.radius, power=2.0)
    pt, ft = ct.ground_terms(e0, e1, caps.radius, power=2.0)
    assert (ft > 0).all() and (pt == 0).all()
    torch.testing.assert_close(fw, ft, atol=TOL, rtol=0)
    torch.testing.assert_close(pw, pt, atol=TOL, rtol=0)


def _points(seed, C=5):
    """Capsule end points (1, C, 3) of a small hand-made set, positions in a 0.3 m box."""
    g = torch.Generator().manual_seed(seed)
    return [torch.rand(1, C, 3, generator=g, dtype=torch.float64) * 0.3 for _ in range(4)]


def test_warp_gradients_match_finite_differences():
    ea0, ea1, eb0, eb1 = _points(7)
    ra = torch.full((5,), 0.08, dtype=torch.float64)
    rb = torch.full((5,), 0.06, dtype=torch.float64)
    inputs = tuple(x.clone().requires_grad_(True) for x in (ea0, ea1, eb0, eb1))
    sd = ct.pair_signed_distance(ea0, ea1, ra, eb0, eb1, rb)
    assert (sd < 0).any()  # some pairs overlap, so the penetration term is not trivially zero

    def f_sd(a0, a1, b0, b1):
        return wk.pair_signed_distance(a0, a1, ra, b0, b1, rb)

    def f_pen(a0, a1, b0, b1):
        return wk.penetration(a0, a1, ra, b0, b1, rb, power=2.0)

    def f_ground(a0, a1, b0, b1):
        return wk.ground_terms(a0 - 0.1, a1 - 0.1, ra)[0]

    # Central differences in float64, step 1e-6 m; torch's gradcheck compares the full Jacobian.
    for f in (f_sd, f_pen, f_ground):
        assert torch.autograd.gradcheck(f, inputs, eps=1e-6, atol=1e-6, rtol=1e-5)


def test_gradients_finite_where_axes_cross_or_segments_are_points():
    z = torch.zeros(1, 1, 3, dtype=torch.float64)
    x = torch.tensor([[[1.0, 0.0, 0.0]]], dtype=torch.float64)
    y = torch.tensor([[[0.0, 1.0, 0.0]]], dtype=torch.float64)
    r = torch.tensor([0.05], dtype=torch.float64)
    cases = [
        (z - 0.5 * x, z + 0.5 * x, z - 0.5 * y, z + 0.5 * y),  # axes cross: distance 0
        (z, z.clone(), z.clone(), z.clone()),  # all four points coincide
        (z, x, y, x + y),  # parallel
    ]
    for mod in (wk, ct):
        for c in cases:
            inp = [v.clone().requires_grad_(True) for v in c]
            pen = mod.penetration(inp[0], inp[1], r, inp[2], inp[3], r, power=2.0)
            grads = torch.autograd.grad(pen.sum(), inp)
            assert all(torch.isfinite(g).all() for g in grads)
    sd = wk.pair_signed_distance(*cases[0][:2], r, *cases[0][2:], r)
    assert float(sd) == pytest.approx(-0.1, abs=2e-7)  # EPS_DIST2 under the root


def test_float32_inputs_and_broadcasting():
    caps = ct.TorchCapsules.from_skeleton(SMPLH22)
    xa, xb = _rand_pair(6, SMPLH22, B=3, N=2)
    xa32 = xa.float().requires_grad_(True)
    ea = caps.endpoints(xa32)
    eb = caps.endpoints(xb[:1].float())  # one partner for all three samples
    pen = wk.penetration(ea[0], ea[1], caps.radius, eb[0], eb[1], caps.radius)
    eb_ref = caps.endpoints(xb[:1].expand(3, -1, -1, -1))
    ref = ct.penetration(*caps.endpoints(xa), caps.radius, *eb_ref, caps.radius)
    assert pen.shape == (3, 2)
    torch.testing.assert_close(pen, ref, atol=1e-5, rtol=0)  # the float32 rounding of the input joints
    (g,) = torch.autograd.grad(pen.sum(), xa32)
    assert g.dtype == torch.float32 and torch.isfinite(g).all()


def test_hand_capsule_groups_and_partner_distance():
    for sk in (SMPLH52, SMPLH22):
        caps = ct.TorchCapsules.from_skeleton(sk)
        table = body_capsules(sk)
        left = {table.names[int(i)] for i in caps.hands[0]}
        right = {table.names[int(i)] for i in caps.hands[1]}
        assert all(n.startswith("left_") for n in left) and all(n.startswith("right_") for n in right)
        assert all(table.part[int(i)] in ("hand", "finger") for i in caps.hands.flatten())
        assert {table.part[int(i)] for i in caps.feet} == {"foot"} and len(caps.feet) == 2
    caps = ct.TorchCapsules.from_skeleton(SMPLH22)
    xa, xb = _rand_pair(8, SMPLH22, B=1, N=3, spread=0.3)
    ea, eb = caps.endpoints(xa), caps.endpoints(xb)
    sd = ct.pair_signed_distance(*ea, caps.radius, *eb, caps.radius)  # (1, 3, C, C): actor first
    d = ct.hand_partner_distance(sd, caps.hands, hands_first=False)  # the second person's hands
    for side in (0, 1):
        h = int(caps.hands[side, 0])
        want = sd[..., :, h].amin(-1)
        torch.testing.assert_close(d[..., side], want)


# The soles (ground, floating, skating on the geometry MuJoCo collides with) ------------------------


def _sole_setup(seed: int = 0, N: int = 6):
    """A synthetic handshake clip's reactor body (planted feet) with some jitter, and its sole model."""
    from remos_sim.physics.ground import sole_model
    from remos_sim.physics.mjcf import person_geometry
    from remos_sim.synth.generate import generate_clip

    clip = generate_clip("handshake", 0)
    x = clip.reactor[:, :22].astype(np.float64)
    soles = sole_model(person_geometry(SMPLH22, x))
    return x, soles


def test_sole_corners_equal_the_physics_sole_corners():
    from remos_sim.physics.ground import sole_corners_w

    x, soles = _sole_setup()
    rng = np.random.default_rng(1)
    y = x[:10] + rng.normal(scale=0.05, size=x[:10].shape)  # feet pitched, rolled, yawed at random
    ts = ct.TorchSoles.from_sole_model(soles, SMPLH22)
    got = ct.sole_corners(torch.tensor(y), ts).numpy()
    assert np.abs(got - sole_corners_w(y, soles)).max() < 1e-12


def test_planted_feet_are_not_pushed_up_any_more():
    """Correctly planted synthetic feet: no ground penetration on the soles (the foot capsule, which the
    first pass used, sits below z = 0 there and would push the feet up)."""
    x, soles = _sole_setup()
    ts = ct.TorchSoles.from_sole_model(soles, SMPLH22)
    caps = ct.TorchCapsules.from_skeleton(SMPLH22)
    xt = torch.tensor(x, requires_grad=True)
    e0, e1 = caps.endpoints(xt)
    old, _ = ct.ground_terms(e0, e1, caps.radius)
    assert float(old.detach().max()) > 0.005  # the foot capsule: several mm "in the floor"
    for mod in (ct, wk):
        pen, _ = mod.ground_terms(*ct.ground_geometry(e0, e1, caps.radius, xt, ts), power=2.0)
        assert float(pen.detach().max()) < 1e-8
        (g,) = torch.autograd.grad(pen.sum(), xt, retain_graph=True)
        assert float(g.abs().max()) < 1e-6


def test_sole_terms_warp_equals_torch_and_finite_differences():
    x, soles = _sole_setup()
    ts = ct.TorchSoles.from_sole_model(soles, SMPLH22)
    caps = ct.TorchCapsules.from_skeleton(SMPLH22)
    rng = np.random.default_rng(2)
    y = x[20:28] + rng.normal(scale=0.01, size=x[20:28].shape) - np.array([0, 0, 0.01])  # some corners below
    outs = {}
    for name, mod in (("torch", ct), ("warp", wk)):
        xt = torch.tensor(y, requires_grad=True)
        e0, e1 = caps.endpoints(xt)
        pen, flt = mod.ground_terms(*ct.ground_geometry(e0, e1, caps.radius, xt, ts), power=2.0)
        vals = (pen, flt)
        grads = [torch.autograd.grad(v.sum(), xt, retain_graph=True)[0] for v in vals]
        outs[name] = (vals, grads)
    pen, flt = outs["torch"][0]
    assert float(pen.detach().sum()) > 0  # some corners are below the floor
    for a, b in zip(outs["torch"][0] + tuple(outs["torch"][1]), outs["warp"][0] + tuple(outs["warp"][1]),
                    strict=True):
        assert float((a - b).detach().abs().max()) < TOL
    # Gradients of the Warp path (sole posing in torch, the kernel under wp.Tape) vs central differences.
    y0 = torch.tensor(y[:3], requires_grad=True)

    def f(z):
        e0, e1 = caps.endpoints(z)
        pen, flt = wk.ground_terms(*ct.ground_geometry(e0, e1, caps.radius, z, ts), power=2.0)
        return pen + flt

    assert torch.autograd.gradcheck(f, (y0,), eps=1e-6, atol=1e-6, rtol=1e-5)


def test_run_means_average_each_run_of_contact_frames():
    g = torch.Generator().manual_seed(0)
    x = torch.randn(3, 9, 2, 2, generator=g, dtype=torch.float64)
    down = torch.rand(3, 9, 2, generator=g) > 0.35
    ref = x.clone()
    for b in range(3):
        for p in range(2):
            n = 0
            while n < 9:
                e = n
                while down[b, n, p] and e + 1 < 9 and down[b, e + 1, p]:
                    e += 1
                if down[b, n, p]:
                    ref[b, n : e + 1, p] = x[b, n : e + 1, p].mean(0)
                n = e + 1
    torch.testing.assert_close(ct.run_means(x, down), ref, atol=1e-12, rtol=0)
