"""Physics: MJCF builder, retargeting, contact statistics, plausibility metrics (fast unit tests)."""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from remos_sim.capsules import body_capsules  # noqa: E402
from remos_sim.physics import ground, mjcf  # noqa: E402
from remos_sim.physics import plausibility as pl  # noqa: E402
from remos_sim.physics.contacts import ContactReader, summarize_contacts  # noqa: E402
from remos_sim.physics.retarget import PersonKinematics, retarget  # noqa: E402
from remos_sim.resources import shipped_path  # noqa: E402
from remos_sim.skeleton import SMPLH22, SMPLH52  # noqa: E402


def _standing(skeleton, N=10, scale=1.0, wave=0.0):
    """(N, J, 3) a canonical T-pose standing on the ground, wrists moving up and down by `wave` [m]."""
    g = mjcf.person_geometry(skeleton)
    x = g.rest_positions * scale
    x[:, 2] -= min(x[a, 2] for a in skeleton.ankles) - 0.08 * scale
    out = np.repeat(x[None], N, axis=0)
    for n in range(N):
        for w in skeleton.wrists:
            out[n, w, 2] += wave * np.sin(n / 3)
    return out


@pytest.mark.parametrize("skeleton", [SMPLH52, SMPLH22])
def test_mjcf_compiles_with_plausible_mass(skeleton):
    for scale in (0.85, 1.0, 1.08):
        g = mjcf.person_geometry(skeleton, _standing(skeleton, 3, scale))
        h = mjcf.standing_height(g)
        _, m = mjcf.compile_scene(mjcf.build_scene([g, g]))
        lay = mjcf.person_layout(m, 0, skeleton)
        assert 1.45 < h < 2.0
        assert 50.0 <= lay.mass <= 100.0, (h, lay.mass)
        assert m.nq == m.nv == 2 * lay.nq
        # the model's rest joint positions are the geometry's (bodies sit on the joints)
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(d.xpos[lay.body_ids], g.rest_positions, atol=2e-6)  # XML: 6 digits


def test_shipped_mjcf_is_regenerated_by_the_builder(tmp_path, cli):
    code, out, err = cli("mjcf", "-o", tmp_path)
    assert code == 0, err
    for name in mjcf.DEFAULT_FILES:
        m = mujoco.MjModel.from_xml_path(str(tmp_path / name))
        assert m.nbody > 20
        # the shipped copy (package data of a wheel, mjcf/ of the repository) is what the builder writes
        assert (tmp_path / name).read_bytes() == shipped_path("mjcf", name).read_bytes(), name
    code, _, err = cli("mjcf", "-o", tmp_path)
    assert code == 2 and err.startswith("error:") and "already exists" in err


def test_person_geometry_keeps_the_clip_bone_lengths():
    x = _standing(SMPLH52, 4, 1.05)
    g = mjcf.person_geometry(SMPLH52, x)
    rest = g.rest_positions
    np.testing.assert_allclose(SMPLH52.bone_lengths(rest), SMPLH52.bone_lengths(x[0]), atol=1e-6)


def test_body_jacobian_matches_mujoco():
    kin = PersonKinematics(mjcf.person_geometry(SMPLH52))
    q = np.random.default_rng(0).normal(0.0, 0.3, kin.model.nq)
    kin.forward(q)
    J = kin.jacobian()
    mujoco.mj_comPos(kin.model, kin.data)
    jp = np.zeros((3, kin.model.nv))
    for j in (5, 20, 40, 51):
        mujoco.mj_jacBody(kin.model, kin.data, jp, None, int(kin.body_ids[j]))
        np.testing.assert_allclose(J[j], jp, atol=1e-10)


def test_retarget_recovers_a_reachable_motion():
    """qpos -> joints -> retarget reproduces the joints (float64, within 1 mm)."""
    kin = PersonKinematics(mjcf.person_geometry(SMPLH52))
    rng = np.random.default_rng(1)
    q0 = np.zeros(kin.model.nq)
    q0[2] = 1.0
    qs = q0 + np.cumsum(rng.normal(0, 0.03, (8, kin.model.nq)), axis=0)
    qs = np.clip(qs, kin.lo, kin.hi)
    targets = np.stack([kin.forward(q) for q in qs])
    res = retarget(kin, targets)
    assert res.residual_mm.max() < 1.0
    assert (res.qpos >= kin.lo - 1e-9).all() and (res.qpos <= kin.hi + 1e-9).all()


def test_retarget_keeps_the_feet_of_a_pose_it_cannot_take():
    """A standing pose whose legs are 6 cm longer than the humanoid's (bone lengths that vary, as a
    sampled motion's do): straight legs cannot reach, so the fit lifts the feet off the floor, by less
    the more they weigh (with pure translation: 6 cm x 18 / (18 + 4 w) for 18 other joints and 4 foot
    joints of weight w; the ankles also pitch). The default w = 4 keeps them nearer the floor."""
    from remos_sim.physics.retarget import RetargetConfig

    kin = PersonKinematics(mjcf.person_geometry(SMPLH22))
    x = _standing(SMPLH22, 3)
    feet = list(SMPLH22.ankles + SMPLH22.toes)
    x[:, [j for j in range(SMPLH22.num_joints) if j not in feet], 2] += 0.06

    def foot_lift(cfg):
        res = retarget(kin, x, config=cfg)
        return float((res.positions[:, feet, 2] - x[:, feet, 2]).mean())

    assert RetargetConfig().foot_weight == 4.0
    equal, weighted = foot_lift(RetargetConfig(foot_weight=1.0)), foot_lift(RetargetConfig())
    assert 0.02 < equal < 0.06  # equal weights: the feet stand 3 cm in the air
    assert weighted < 0.75 * equal  # measured: 1.9 cm against 2.9 cm


def test_retarget_does_not_restart_every_frame_of_a_pose_out_of_reach():
    """The legs 6 cm too long at every frame: the first frame's restart ends 10+ mm off, and the later
    frames, as far off, are not solved afresh again (each restart costs 48 Gauss-Newton steps)."""
    kin = PersonKinematics(mjcf.person_geometry(SMPLH22))
    x = _standing(SMPLH22, 12, wave=0.02)
    feet = list(SMPLH22.ankles + SMPLH22.toes)
    x[:, [j for j in range(SMPLH22.num_joints) if j not in feet], 2] += 0.06
    calls = []
    start = kin.initial_qpos
    kin.initial_qpos = lambda target: calls.append(1) or start(target)
    res = retarget(kin, x)
    assert res.residual_mm.min() > 10.0  # out of reach at every frame ...
    assert len(calls) <= 3  # ... tried afresh at the first frame (and its start), not at all 12


def _touching_pair():
    """Actor and reactor facing each other with the right hands overlapping by about 1 cm."""
    x = _standing(SMPLH22, 1)[0]
    R = np.array([[-1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0]])  # yaw 180 degrees
    y = x @ R.T
    caps = body_capsules(SMPLH22)
    hand = caps.names.index("right_hand")
    _, a_end = caps.segments(x)
    # place the reactor so its hand capsule end sits 2 r - 1 cm from the actor's along x
    _, b_end = caps.segments(y)
    shift = a_end[hand] - b_end[hand] + np.array([0.0, 0.0, 2 * caps.radius[hand] - 0.01])
    return x, y + shift


def test_contact_statistics_match_mujoco_contact_list():
    x, y = _touching_pair()
    geoms = [mjcf.person_geometry(SMPLH22, p[None]) for p in (x, y)]
    _, m = mjcf.compile_scene(mjcf.build_scene(geoms))
    d = mujoco.MjData(m)
    parts, kinds = {}, {}
    caps = body_capsules(SMPLH22)
    for i, p in enumerate((x, y)):
        lay = mjcf.person_layout(m, i, SMPLH22)
        kin = PersonKinematics(geoms[i])
        d.qpos[lay.qpos_adr[0]:lay.qpos_adr[1]] = retarget(kin, p[None]).qpos[0]
        for g, name in zip(lay.geom_ids, lay.geom_part, strict=True):
            parts[int(g)] = ("actor:", "reactor:")[i] + name
            kinds[int(g)] = dict(zip(caps.names, caps.part, strict=True)).get(name, "")
    ground = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    parts[ground] = "ground"
    mujoco.mj_forward(m, d)
    rec = ContactReader(m, parts, kinds).read(d, 7)
    # MuJoCo's own list: every contact is either person-person or person-ground here
    assert len(rec) == d.ncon > 0
    f = np.zeros(6)
    forces = []
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, f)
        forces.append(f[0])
    np.testing.assert_allclose(np.sort(rec.force), np.sort(forces), rtol=1e-12)
    np.testing.assert_allclose(np.sort(rec.depth), np.sort(-d.contact.dist[: d.ncon]), rtol=1e-12)
    person = rec.part2 != "ground"
    assert {"actor:right_hand|reactor:right_hand"} == {f"{a}|{b}" for a, b in zip(rec.part1[person], rec.part2[person],
                                                                               strict=True)}
    assert rec.depth[person].max() == pytest.approx(0.01, abs=2e-3)
    np.testing.assert_allclose(np.linalg.norm(rec.normal_w, axis=1), 1.0, atol=1e-9)
    s = summarize_contacts(rec, num_frames=10, hand_names=["left_hand", "right_hand"])
    assert s["hands"]["frames"] == [7]
    # the kinematic inter-person penetration agrees with MuJoCo's depth
    assert pl.inter_person_penetration_mm(x[None], y[None], SMPLH22)[0] == pytest.approx(10.0, abs=2.0)


def test_segment_closest_points_against_brute_force():
    """The closest points lie on their segments, are as close as dense sampling finds, and their gap is
    capsules.segment_distance (float64, 1e-12)."""
    from remos_sim.capsules import segment_closest_points, segment_distance

    rng = np.random.default_rng(3)
    p0, p1, q0, q1 = (rng.normal(size=(50, 3)) for _ in range(4))
    s_, t_, cp, cq = segment_closest_points(p0, p1, q0, q1)
    np.testing.assert_allclose(cp, p0 + s_[:, None] * (p1 - p0), atol=1e-12)
    np.testing.assert_allclose(cq, q0 + t_[:, None] * (q1 - q0), atol=1e-12)
    d = np.linalg.norm(cp - cq, axis=-1)
    np.testing.assert_allclose(d, segment_distance(p0, p1, q0, q1), atol=1e-12)
    s = np.linspace(0, 1, 401)
    for k in range(50):
        a = p0[k] + s[:, None] * (p1[k] - p0[k])
        b = q0[k] + s[:, None] * (q1[k] - q0[k])
        brute = np.linalg.norm(a[:, None] - b[None], axis=-1).min()
        assert d[k] <= brute + 1e-12 and d[k] == pytest.approx(brute, abs=5e-3)


def test_ground_metrics():
    """On the sole model: feet flat on z = 0 measure 0; a sunk or lifted clip measures its offset."""
    x = _standing(SMPLH22, 5)
    soles = ground.sole_model(mjcf.person_geometry(SMPLH22, x))
    assert np.abs(ground.kinematic_heights(x, SMPLH22, soles).lowest_z).max() < 1e-9
    lifted = x + np.array([0.0, 0.0, 0.1])
    np.testing.assert_allclose(pl.floating_mm(lifted, SMPLH22, soles=soles), 95.0, atol=1e-6)
    sunk = x - np.array([0.0, 0.0, 0.03])
    np.testing.assert_allclose(pl.ground_penetration_mm(sunk, SMPLH22, soles=soles), 30.0, atol=1e-6)
    # a foot sliding 1 cm per frame while on the ground skates 10 mm
    slide = x.copy()
    slide[:, :, 0] += 0.01 * np.arange(5)[:, None]
    assert pl.foot_skating_mm(slide, SMPLH22, soles=soles) == pytest.approx(10.0, abs=1e-6)
    assert pl.foot_skating_mm(lifted, SMPLH22, soles=soles).size == 0  # 10 cm up: no foot on the ground
    assert pl.tracked_share(x, x + np.array([0.6, 0, 0])) == 0.0


def test_reaction_report_sees_a_sunk_reaction_and_a_tracked_one():
    """The per-reaction physical metrics of `remos-sim eval --physics`: the true reaction is tracked closely
    with little ground penetration; the same reaction 5 cm lower penetrates the ground by about 50 mm on the
    true reactor's soles (tolerance 10 mm) and floats no more."""
    from remos_sim.physics.plausibility import reaction_report
    from remos_sim.synth.generate import SynthConfig, generate_clip

    clip = generate_clip("handshake", 3, SynthConfig(seconds=3.0))
    from remos_sim.physics.fidelity import clip_planned_contacts

    true = reaction_report(clip.actor, clip.reactor, clip.skeleton, clip.fps, soles_from=clip.reactor,
                           planned=clip_planned_contacts(clip))
    sunk = reaction_report(clip.actor, clip.reactor - [0.0, 0.0, 0.05], clip.skeleton, clip.fps,
                           soles_from=clip.reactor)
    assert set(true) >= {"inter_person_penetration_mm", "ground_penetration_mm", "floating_mm", "foot_skating_mm",
                         "residual_force_N", "tracking_error_mm", "unstable"}
    assert true["ground_penetration_mm"] < 5.0 and true["tracking_error_mm"] < 40.0 and true["unstable"] == 0.0
    assert true["residual_torque_Nm"] > 0.0 and "contact_recall_near" not in sunk
    # the planned handshake happens: in the input joints and in the simulation
    assert true["kin_contact_recall_near"] == 1.0 and true["contact_recall_near"] >= 0.9
    assert abs(sunk["ground_penetration_mm"] - true["ground_penetration_mm"] - 50.0) < 10.0
    assert sunk["floating_mm"] <= true["floating_mm"] + 1e-9


def test_capsule_surface_distance_matches_mujoco():
    """CapsuleSet.surface_distance between two persons' capsules is MuJoCo's own signed geom distance
    (mj_geomDistance of the same capsules, built with MjSpec), overlaps (< 0) included, to 1e-9 m."""
    caps = body_capsules(SMPLH52)
    rng = np.random.default_rng(0)
    x, y = (rng.normal(scale=0.25, size=(2, SMPLH52.num_joints, 3)) for _ in range(2))
    ix, iy = np.arange(0, len(caps), 3), np.arange(1, len(caps), 4)
    got = caps.surface_distance(x, y, ix, iy)  # (2, |ix|, |iy|)
    assert got.shape == (2, len(ix), len(iy)) and (got < 0).any() and (got > 0).any()
    for n in range(2):
        spec = mujoco.MjSpec()
        for person, idx in ((x[n], ix), (y[n], iy)):
            p0, p1 = caps.segments(person)
            for c in idx:
                spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[*p0[c], *p1[c]],
                                        size=[caps.radius[c], 0, 0])
        m = spec.compile()
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        ref = np.array([[mujoco.mj_geomDistance(m, d, i, len(ix) + j, 10.0, None) for j in range(len(iy))]
                        for i in range(len(ix))])
        np.testing.assert_allclose(got[n], ref, atol=1e-9)
