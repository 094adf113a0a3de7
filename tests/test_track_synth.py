"""Tracking synthetic clips with planned hand contact: the simulated contacts land in the planned frames.

A clip's ``meta_json["contacts"]`` plans, per contact, a hand of one person (``actor:right_hand``), a part
of the other (``reactor:left_hand``) and the frames ``[start, end)`` in which they touch
(docs/formats.md). After tracking, a planned frame counts as found where the contact record holds a
contact between a capsule of that hand and a capsule of that part (the part table
``remos_sim.capsules.CONTACT_PARTS``), an overlap or a near contact within ``TrackConfig.hand_contact_margin`` (1 cm).

Bounds (measured shares in the notes): each handshake (a held grasp) >= 80 % of its planned frames;
the high fives (a 4-5 frame slap whose hands rebound in the simulation) >= 60 % of their planned
frames together; hand contacts more than 5 frames (0.25 s) from any planned interval <= 10 % of the
planned frames.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from remos_sim.physics.fidelity import clip_planned_contacts, planned_frames_found  # noqa: E402
from remos_sim.physics.simfile import track_stats  # noqa: E402
from remos_sim.physics.tracker import TrackConfig, track  # noqa: E402

synth = pytest.importorskip("remos_sim.synth")

FAR = 5  # frames


def _found(clip, result) -> tuple[int, int, int]:
    """(planned frames, planned frames with the planned contact, hand-contact frames far from any plan)."""
    planned_frames, found, _ = planned_frames_found(result.contacts, clip_planned_contacts(clip), clip.skeleton)
    planned = {f for c in clip_planned_contacts(clip) for f in range(c.start, c.end)}
    stats = track_stats(result, clip.skeleton)
    hand_frames = stats["contacts"]["hands"]["frames"]
    far = [f for f in hand_frames if min(abs(f - p) for p in planned) > FAR]
    return planned_frames, found, len(far)


@pytest.fixture(scope="module")
def tracked():
    cfg = TrackConfig()
    out = {}
    for family, seeds in (("handshake", (0, 1)), ("high_five", (0, 1, 2, 3))):
        for seed in seeds:
            clip = synth.generate_clip(family, seed)
            assert clip.meta["contacts"], f"{family} {seed} plans no contact"
            out[family, seed] = clip, track(clip, cfg)
    return out


def test_handshake_contacts_found_in_planned_frames(tracked):
    for (family, seed), (clip, r) in tracked.items():
        if family != "handshake":
            continue
        assert r.unstable_frame == -1
        planned, found, far = _found(clip, r)
        assert found >= 0.8 * planned, (seed, found, planned)
        assert far <= 0.1 * planned, (seed, far, planned)


def test_high_five_contacts_found_in_planned_frames(tracked):
    planned = found = far = 0
    for (family, _), (clip, r) in tracked.items():
        if family != "high_five":
            continue
        assert r.unstable_frame == -1
        p, f, x = _found(clip, r)
        planned, found, far = planned + p, found + f, far + x
    assert found >= 0.6 * planned, (found, planned)
    assert far <= 0.1 * planned, (far, planned)


def test_near_contacts_have_no_force_and_lie_within_the_margin(tracked):
    clip, r = tracked["handshake", 0]
    rec = r.contacts
    near = rec.near
    assert near.any() and (rec.depth[~near] >= 0).all()
    assert (rec.depth[near] > -r.config.hand_contact_margin - 1e-9).all()
    assert (rec.force[near] == 0).all()
    # overlaps carry MuJoCo's normal force: somewhere in the grasp the hands press on each other
    person = rec.part2.astype(str) != "ground"
    assert (rec.force[person & ~near] > 0).any()


def test_stats_and_sim_keys_keep_near_contacts_apart(tracked):
    """SIM.npz's contact_near is the record's flag; STATS counts MuJoCo person contacts and near-only frames
    apart (disjoint), for the persons and for the hands."""
    from remos_sim.physics.simfile import sim_arrays

    for (family, seed), (clip, r) in tracked.items():
        rec = r.contacts
        np.testing.assert_array_equal(sim_arrays(r)["contact_near"], rec.near)
        s = track_stats(r, clip.skeleton)["contacts"]
        person = rec.part2.astype(str) != "ground"
        real = np.unique(rec.frame[person & ~rec.near])
        assert s["person_contact_frames"] == len(real), (family, seed)
        assert s["person_near_frames"] == len(np.setdiff1d(rec.frame[person & rec.near], real)), (family, seed)
        assert not set(s["hands"]["frames"]) & set(s["hands"]["near_frames"])
        assert s["num_near_contacts"] == int(rec.near.sum()) and s["num_contacts"] == int((~rec.near).sum())
        assert all(p["force_max_n"] >= p["force_mean_n"] - 1e-9 for p in s["pairs"].values())
    # STATS of a clip that plans contacts carry the contact fidelity of the simulation: the tracked
    # reference handshake holds the hands through the planned window
    from remos_sim.physics.simfile import sim_clip

    clip, r = tracked["handshake", 0]
    fid = sim_clip(clip, r)[1]["contact_fidelity"]
    assert fid["planned_frames"] == sum(c["end"] - c["start"] for c in clip.meta["contacts"])
    assert fid["recall_near"] >= 0.9 and fid["recall_touch"] >= 0.8 and fid["precision_touch"] >= 0.9, fid


def test_no_margin_records_overlaps_only(tracked):
    clip, _ = tracked["handshake", 0]
    r = track(clip, TrackConfig(hand_contact_margin=0.0))
    assert (r.contacts.depth >= -1e-9).all() and not r.contacts.near.any()


def test_synthetic_planted_feet_neither_sink_nor_float(tracked):
    """The generator plants the feet flat (ankle ~8.5 cm, ball joint 4 cm up): on the soles that is 0 mm of
    penetration and floating (the capsule measure said ~10 mm), and the simulation keeps them within the
    contact's few millimetres (measured on these real-setup clips: 2.1-3.2 mm mean; the turning feet pivot
    on their heels, which stay on the floor)."""
    for (family, seed), (clip, result) in tracked.items():
        s = track_stats(result, clip.skeleton)
        for who in ("actor", "reactor"):
            kin, sim = s["kinematic"][who], s["simulated"][who]
            assert kin["ground_penetration_mm"]["max"] < 0.5, (family, seed, who, kin)
            assert kin["floating_mm"]["mean"] < 0.5, (family, seed, who, kin)
            assert sim["ground_penetration_mm"]["mean"] < 5.0 and sim["floating_mm"]["mean"] < 1.0, (family, seed, who)
