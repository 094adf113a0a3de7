"""The contact-fidelity metric (physics.fidelity) on constructed touches with known counts."""

from __future__ import annotations

import numpy as np
import pytest

from remos_sim.capsules import body_capsules
from remos_sim.errors import InputError
from remos_sim.physics import fidelity as fd
from remos_sim.physics.contacts import ContactRecord
from remos_sim.skeleton import SMPLH22, SMPLH52

# the reactor's right hand shakes the actor's right hand on frames [10, 20) (listed for both hands)
PLAN = [fd.PlannedContact(hand="reactor:right_hand", other="actor:right_hand", start=10, end=20, kind="grasp"),
        fd.PlannedContact(hand="actor:right_hand", other="reactor:right_hand", start=10, end=20, kind="grasp")]


def _touches(rows) -> fd.Touches:
    """rows: (frame, part1, part2, near)."""
    f, a, b, n = zip(*rows, strict=True)
    return fd.Touches(np.asarray(f), np.asarray(a), np.asarray(b), np.asarray(n, bool))


def _score(rows, plan=PLAN, skeleton=SMPLH52, fps=20.0):
    return fd.contact_fidelity(_touches(rows), plan, num_frames=40, fps=fps, skeleton=skeleton)


def test_exact_counts_with_near_and_mujoco_contacts():
    """tol = 0.15 s * 20 fps = 3 frames. A MuJoCo palm contact at frame 15 recalls planned frames 12..18 of
    each hand (7 of 10); a near finger contact at 21 adds 18, 19; a near contact at 25 is too late for
    either; a fist on the chest at 14 touches the wrong part; a foot on the ground counts nowhere."""
    rows = [(15, "actor:right_palm", "reactor:right_palm", False),
            (21, "actor:right_palm", "reactor:right_index1", True),
            (25, "actor:right_palm", "reactor:right_palm", True),
            (14, "actor:spine3", "reactor:right_palm", False),
            (15, "actor:left_foot", "ground", False)]
    r = _score(rows)
    assert r.planned_frames == 20
    assert (r.recalled_touch, r.recalled_near) == (14, 16)
    assert r.recall_touch == pytest.approx(0.7) and r.recall_near == pytest.approx(0.8)
    # touch events (hand, frame): MuJoCo: actor hand @15, reactor hand @14 and @15 (both planned hands)
    assert (r.touch_events_touch, r.matched_touch) == (3, 3) and r.precision_touch == 1.0
    # near level adds both hands @21 (matched: 19 + 3 >= 21) and @25 (unmatched)
    assert (r.touch_events_near, r.matched_near) == (7, 5) and r.precision_near == pytest.approx(5 / 7)
    d = r.to_dict()
    assert d["recall_touch"] == pytest.approx(0.7) and d["planned_frames"] == 20


@pytest.mark.parametrize("frame, recalled, matched", [(22, 1, 1), (23, 0, 0), (7, 1, 1), (6, 0, 0)])
def test_tolerance_edges(frame, recalled, matched):
    """A touch exactly tol = 3 frames past the last planned frame (19) or before the first (10) counts,
    one frame further does not."""
    r = _score([(frame, "reactor:right_palm", "actor:right_palm", False)])
    assert r.recalled_touch == 2 * recalled and r.recalled_near == 2 * recalled
    assert r.touch_events_touch == 2 and r.matched_touch == 2 * matched


def test_tolerance_follows_fps_and_config():
    rows = [(23, "reactor:right_palm", "actor:right_palm", False)]
    assert _score(rows, fps=40.0).recalled_touch == 2 * 3  # tol = 6 frames: 17, 18, 19 of each hand
    exact = fd.contact_fidelity(_touches(rows), PLAN, num_frames=40, fps=20.0, skeleton=SMPLH52,
                                config=fd.FidelityConfig(tolerance_s=0.0))
    assert exact.recalled_touch == 0 and exact.matched_touch == 0
    with pytest.raises(InputError):
        fd.FidelityConfig(tolerance_s=-1.0)


def test_no_plan_no_touch_is_undefined_and_pools():
    none = fd.Touches(np.zeros(0, int), np.zeros(0, str), np.zeros(0, str), np.zeros(0, bool))
    r = fd.contact_fidelity(none, [], num_frames=10, fps=20.0, skeleton=SMPLH52)
    assert np.isnan(r.recall_touch) and np.isnan(r.precision_near) and r.to_dict()["recall_near"] is None
    a = _score([(15, "actor:right_palm", "reactor:right_palm", False)])
    p = fd.pool([a, r, a])
    assert p.planned_frames == 40 and p.recall_touch == pytest.approx(a.recall_touch)


def test_sim_arrays_and_record_give_the_same_counts_and_old_files_read_depth():
    rows = [(15, "actor:right_palm", "reactor:right_palm", False), (21, "actor:right_palm", "reactor:right_palm", True)]
    t = _touches(rows)
    C = len(rows)
    rec = ContactRecord(t.frame.astype(np.int32), t.part1, t.part2, np.zeros((C, 3)), np.tile([1.0, 0, 0], (C, 1)),
                        np.where(t.near, -0.004, 0.002), np.where(t.near, 0.0, 30.0), np.where(t.near, 0.0, 40.0),
                        t.near)
    want = _score(rows)
    assert fd.contact_fidelity(rec, PLAN, num_frames=40, fps=20.0, skeleton=SMPLH52) == want
    arrays = rec.arrays()
    assert fd.contact_fidelity(arrays, PLAN, num_frames=40, fps=20.0, skeleton=SMPLH52) == want
    old = {k: v for k, v in arrays.items() if k != "contact_near"}
    assert fd.contact_fidelity(old, PLAN, num_frames=40, fps=20.0, skeleton=SMPLH52) == want


def test_planned_contacts_from_meta_and_bad_input():
    meta = {"contacts": [{"hand": "actor:right_hand", "other": "reactor:chest", "start": 3, "end": 9, "kind": "push"}]}
    (c,) = fd.planned_contacts(meta)
    assert (c.hand, c.other, c.start, c.end, c.kind) == ("actor:right_hand", "reactor:chest", 3, 9, "push")
    assert fd.planned_contacts({}) == []
    for bad in ({"hand": "actor:right_hand", "other": "actor:chest", "start": 0, "end": 1},
                {"hand": "actor:head", "other": "reactor:chest", "start": 0, "end": 1},
                {"hand": "actor:right_hand", "other": "reactor:chest", "start": 5, "end": 1},
                {"hand": "actor:right_hand"}):
        with pytest.raises(InputError):
            fd.planned_contacts({"contacts": [bad]})
    with pytest.raises(InputError):
        fd.part_capsules("elbow_pad", SMPLH52)
    # a hand on the body-only skeleton is its hand and wrist capsules
    assert fd.part_capsules("right_hand", SMPLH22) == {"right_hand", "right_wrist"}
    assert "right_index1" in fd.part_capsules("right_hand", SMPLH52)


def test_observed_contacts_are_runs_per_hand_and_part():
    rows = [(f, "actor:right_palm", "reactor:spine3", False) for f in (4, 5, 6, 9)]
    rows += [(5, "actor:left_palm", "reactor:left_palm", True), (7, "actor:left_foot", "ground", False)]
    obs = fd.observed_contacts(_touches(rows), num_frames=12, skeleton=SMPLH52)
    got = {(c.hand, c.other, c.start, c.end) for c in obs}
    assert got == {("actor:right_hand", "reactor:chest", 4, 7), ("actor:right_hand", "reactor:chest", 9, 10),
                   ("actor:left_hand", "reactor:left_hand", 5, 6), ("reactor:left_hand", "actor:left_hand", 5, 6)}
    touch_only = fd.observed_contacts(_touches(rows), num_frames=12, skeleton=SMPLH52, level="touch")
    assert all(c.hand == "actor:right_hand" for c in touch_only)
    # a reaction scored against the contacts it made itself recalls everything
    r = fd.contact_fidelity(_touches(rows), obs, num_frames=12, fps=20.0, skeleton=SMPLH52)
    assert r.recall_near == 1.0 and r.precision_near == 1.0


def _facing_pair(gaps: np.ndarray):
    """(N, J, 3) actor and reactor (smplh22 T-poses facing each other) whose right hand capsules' surfaces
    are `gaps[n]` [m] apart at frame n (the reactor's hand above the actor's)."""
    from remos_sim.physics import mjcf

    g = mjcf.person_geometry(SMPLH22)
    x = g.rest_positions.copy()
    y = x @ np.diag([-1.0, -1.0, 1.0])  # yaw 180 degrees
    caps = body_capsules(SMPLH22)
    h = caps.names.index("right_hand")
    _, a_end = caps.segments(x)
    _, b_end = caps.segments(y)
    out_a, out_b = [], []
    for gap in gaps:
        out_a.append(x)
        out_b.append(y + a_end[h] - b_end[h] + np.array([0.0, 0.0, 2 * caps.radius[h] + gap]))
    return np.stack(out_a), np.stack(out_b)


def test_kinematic_touches_on_capsule_surface_distances():
    gaps = np.full(30, 0.03)
    gaps[10:20] = 0.005  # near (within 1 cm)
    gaps[12:15] = -0.004  # overlap: a touch
    a, b = _facing_pair(gaps)
    t = fd.kinematic_touches(a, b, SMPLH22)
    sel = (t.part1 == "actor:right_hand") & (t.part2 == "reactor:right_hand")
    assert sorted(t.frame[sel & ~t.near].tolist()) == [12, 13, 14]
    assert sorted(t.frame[sel & t.near].tolist()) == [10, 11, 15, 16, 17, 18, 19]
    sel_r = (t.part1 == "reactor:right_hand") & (t.part2 == "actor:right_hand")
    assert sorted(t.frame[sel_r].tolist()) == list(range(10, 20))
    plan = [fd.PlannedContact(hand="reactor:right_hand", other="actor:right_hand", start=10, end=20)]
    r = fd.contact_fidelity(t, plan, num_frames=30, fps=20.0, skeleton=SMPLH22)
    assert r.recalled_near == 10 and r.recalled_touch == 8  # the overlap 12..14, +-3 frames: 10..17


def test_penetration_off_the_planned_touches_leaves_out_only_their_own_capsules():
    """A synthetic handshake's reference overlaps the partner's hand capsules (the grasp) and nothing else:
    its penetration off the planned touches is 0 while the plain one is not; the same pair pushed 0.3 m
    into each other passes through elsewhere too, and that counts. The mask covers the planned hands'
    capsules on the planned frames +-3 (0.15 s at 20 fps), nothing else."""
    from remos_sim.physics.plausibility import inter_person_penetration_mm
    from remos_sim.skeleton import body_skeleton
    from remos_sim.synth import SynthConfig, generate_clip

    clip = generate_clip("handshake", 12345, SynthConfig(seconds=4, setup="v4"))
    sk = body_skeleton(clip.skeleton)
    b = clip.skeleton.body_indices
    a, r = (np.asarray(x, np.float64)[:, b] for x in (clip.actor, clip.reactor))
    planned = fd.clip_planned_contacts(clip)
    mask = fd.planned_pairs_mask(planned, num_frames=clip.num_frames, fps=clip.fps, skeleton=sk)
    caps = body_capsules(sk)
    side = planned[0].hand.split(":")[1]
    assert all(p.hand.split(":")[1] == p.other.split(":")[1] == side for p in planned)  # one hand in the other
    hands = sorted(caps.names.index(n) for n in fd.part_capsules(side, sk))
    on = np.zeros(clip.num_frames, bool)
    on[min(p.start for p in planned) - 3:max(p.end for p in planned) + 3] = True
    expect = np.zeros_like(mask)
    expect[np.ix_(on, hands, hands)] = True
    np.testing.assert_array_equal(mask, expect)
    plain = inter_person_penetration_mm(a, r, sk)
    assert plain.max() > 5.0 and inter_person_penetration_mm(a, r, sk, exclude=mask).max() == 0.0
    d = np.zeros(3)
    d[:2] = (a[:, 0, :2] - r[:, 0, :2]).mean(0)
    into = r + 0.3 * d / np.linalg.norm(d)
    assert inter_person_penetration_mm(a, into, sk, exclude=mask).mean() > 20.0
    with pytest.raises(InputError, match="exclude"):
        inter_person_penetration_mm(a, r, sk, exclude=mask[:, :1])
