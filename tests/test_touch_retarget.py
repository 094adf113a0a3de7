"""Contact-aware retargeting and a grasp that holds in MuJoCo (issue 18).

Recall here is strict: the share of planned frames in which the planned hand is in MuJoCo contact (not a
near contact) with normal force > 0 with the planned part of the partner in that very frame
(``FidelityConfig(tolerance_s=0)``). Measured on the generated clips of the tests: the handshake,
seed 3, plain 0.83, contact-aware 1.00; the pull, seed 1, with the reactor moved 4 cm back from the
actor, plain 0.46, contact-aware 0.97. The actor's hand on the reactor's body closes the same way: the
shoulder touch, seed 0, plain 0.09, contact-aware 1.00; the push, seed 0, 0.69 and 0.94.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("mujoco")

from remos_sim.errors import InputError  # noqa: E402
from remos_sim.physics.fidelity import FidelityConfig, clip_planned_contacts, contact_fidelity  # noqa: E402
from remos_sim.physics.mjcf import person_geometry  # noqa: E402
from remos_sim.physics.retarget import PersonKinematics, RetargetConfig, _ramp, hand_calls, retarget  # noqa: E402
from remos_sim.physics.tracker import TrackConfig, track, track_arrays  # noqa: E402

synth = pytest.importorskip("remos_sim.synth")


def _strict_touch(clip, result) -> tuple[float, float]:
    """(strict MuJoCo-contact recall with force > 0, mean person-contact normal force [N] over planned frames)."""
    rec = result.contacts
    rec = rec.select(rec.near | (rec.force > 0))
    planned = clip_planned_contacts(clip)
    f = contact_fidelity(rec, planned, num_frames=clip.num_frames, fps=clip.fps, skeleton=clip.skeleton,
                         config=FidelityConfig(tolerance_s=0.0))
    person = ~rec.near & (rec.part2 != "ground")
    force = [rec.force[person & (rec.frame == n)].sum() for c in planned for n in range(c.start, c.end)]
    return f.recall_touch, float(np.mean(force))


def _moved_back(clip, metres: float) -> np.ndarray:
    """The reactor's joints moved horizontally `metres` away from the actor (its mean pelvis direction)."""
    x = np.asarray(clip.reactor, np.float64).copy()
    d = x[:, 0, :2].mean(0) - np.asarray(clip.actor)[:, 0, :2].mean(0)
    x[..., :2] += metres * d / np.linalg.norm(d)
    return x


def test_grasp_keeps_mujoco_contact_through_a_shake():
    clip = synth.generate_clip("handshake", 3)
    (c, *_) = clip_planned_contacts(clip)
    wrist = clip.skeleton.joint_names.index("right_wrist")
    assert np.ptp(clip.actor[c.start:c.end, wrist, 2]) > 0.05  # the hands do shake in the window
    r = track(clip, TrackConfig(touch="planned"))
    assert r.unstable_frame == -1 and (r.fall_frame == -1).all()
    recall, force = _strict_touch(clip, r)
    assert recall >= 0.8, recall
    assert force > 2.0, force  # the hands press, they do not only touch


def test_contact_aware_retargeting_raises_recall_of_a_hand_that_misses():
    clip = synth.generate_clip("pull", 1)
    reactor = _moved_back(clip, 0.04)
    plan = clip_planned_contacts(clip)
    plain = track_arrays([clip.actor, reactor], clip.skeleton, clip.fps)
    aware = track_arrays([clip.actor, reactor], clip.skeleton, clip.fps, touch=plan)
    (r0, _), (r1, _) = _strict_touch(clip, plain), _strict_touch(clip, aware)
    assert r1 >= 0.8 and r1 >= r0 + 0.2, (r0, r1)
    assert aware.unstable_frame == -1 and (aware.fall_frame == -1).all()


@pytest.mark.parametrize("family", ["shoulder_touch", "push"])
def test_the_actors_hand_lands_on_the_reactor(family):
    # the actor's hand on the reactor's upper arm or chest: plain retargeting leaves it 3-20 mm short
    # (strict recall, seed 0: shoulder touch 0.09, push 0.69); closed contact-aware it lands (1.00, 0.94;
    # the push's mean normal force 18 -> 52 N)
    clip = synth.generate_clip(family, 0)
    plan = clip_planned_contacts(clip)
    assert plan and all(c.hand.startswith("actor:") and not c.other.endswith("_hand") for c in plan)
    plain, aware = (track(clip, TrackConfig(touch=t)) for t in ("none", "planned"))
    assert aware.unstable_frame == -1 and (aware.fall_frame == -1).all()
    (r0, f0), (r1, f1) = _strict_touch(clip, plain), _strict_touch(clip, aware)
    assert r1 >= 0.9 and r1 >= r0 + 0.2, (r0, r1)
    assert f1 > f0, (f0, f1)


@pytest.fixture(scope="module")
def retargeted():
    clip = synth.generate_clip("pull", 1)
    sk = clip.skeleton
    x = _moved_back(clip, 0.04)
    kin = PersonKinematics(person_geometry(sk, x))
    actor = retarget(PersonKinematics(person_geometry(sk, np.asarray(clip.actor, np.float64))),
                     np.asarray(clip.actor, np.float64))
    plain = retarget(kin, x)
    plan = clip_planned_contacts(clip)
    return clip, kin, x, actor, plain, plan, retarget(kin, x, touch=plan, partner=actor.positions)


def test_retargeting_outside_the_plan_is_bit_identical(retargeted):
    clip, kin, x, actor, plain, plan, aware = retargeted
    ramp = RetargetConfig().touch_ramp
    on = np.zeros(clip.num_frames, bool)
    for c in plan:  # the planned windows and their ramps
        on[max(c.start - ramp, 0):c.end + ramp] = True
    assert np.array_equal(aware.qpos[~on], plain.qpos[~on])
    assert np.array_equal(aware.positions[~on], plain.positions[~on])
    assert not np.array_equal(aware.qpos[on], plain.qpos[on])
    # a plan that calls for nothing, or none at all: the plain solution
    assert np.array_equal(retarget(kin, x, touch=[], partner=actor.positions).qpos, plain.qpos)
    assert np.array_equal(retarget(kin, x, touch=plan, partner=actor.positions,
                                   config=RetargetConfig(touch_weight=0.0)).qpos, plain.qpos)


def _capsule_gaps(clip, actor: np.ndarray, reactor: np.ndarray, plan) -> np.ndarray:
    """(F, H) surface distance [m] of each palm and finger capsule of the planned reactor hands to the
    nearest capsule of the planned actor part, over the planned frames."""
    from remos_sim.capsules import body_capsules, contact_part_indices, segment_distance

    caps = body_capsules(clip.skeleton)
    out = []
    for side, w, part in hand_calls(plan, clip.num_frames):
        h = [i for i in contact_part_indices(caps, f"{side}_hand") if caps.part[i] in ("hand", "finger")]
        o = contact_part_indices(caps, part)
        (a0, a1), (r0, r1) = caps.segments(actor), caps.segments(reactor)
        on = w > 0
        d = segment_distance(r0[on][:, h, None], r1[on][:, h, None], a0[on][:, None, o], a1[on][:, None, o])
        out.append((d - caps.radius[h][None, :, None] - caps.radius[o][None, None, :]).min(-1))
    return np.concatenate(out)


def test_contact_aware_retargeting_closes_the_hand_within_the_joint_ranges(retargeted):
    clip, kin, x, actor, plain, plan, aware = retargeted
    assert (aware.qpos >= kin.lo - 1e-12).all() and (aware.qpos <= kin.hi + 1e-12).all()
    before, after = (_capsule_gaps(clip, actor.positions, r.positions, plan) for r in (plain, aware))
    # the palm and fingers close onto the partner's hand: the median shortfall of a capsule (its distance
    # where it does not reach) falls from 19 mm to 2.3 mm (measured; within 5 mm of the surface: 23 % of the
    # capsule-frames before, 60 % after); the proximal finger capsules sit
    # inside the palm and cannot reach on their own
    short = [np.median(np.maximum(g, 0.0)) for g in (before, after)]
    assert short[0] > 0.015 and short[1] < 0.005, short
    assert (np.abs(after) < 0.005).mean() > (np.abs(before) < 0.005).mean() + 0.25
    # only the called-for arms move: the legs, the spine and the head keep their plain joints
    keep = [clip.skeleton.joint_names.index(n) for n in ("left_knee", "right_ankle", "spine3", "head")]
    assert np.array_equal(aware.positions[:, keep], plain.positions[:, keep])


def test_hand_calls_and_ramp():
    from remos_sim.physics.fidelity import PlannedContact

    plan = [PlannedContact(hand="actor:left_hand", other="reactor:right_hand", start=2, end=6),
            PlannedContact(hand="actor:right_hand", other="reactor:chest", start=0, end=3)]
    calls = hand_calls(plan, 8)
    assert [(s, p) for s, _, p in calls] == [("right", "left_hand")]  # the push onto the chest is no reactor call
    assert calls[0][1].tolist() == [0, 0, 1, 1, 1, 1, 0, 0]
    # the actor's hand closes onto the reactor's body; the hand in the reactor's hand is the reactor's call
    calls = hand_calls(plan, 8, person="actor")
    assert [(s, p) for s, _, p in calls] == [("right", "chest")]
    assert calls[0][1].tolist() == [1, 1, 1, 0, 0, 0, 0, 0]
    # a predicted touch plan: the pairs name the reactor's part first
    predicted = SimpleNamespace(pairs=["reactor:left_upper_arm|actor:right_hand", "reactor:right_hand|actor:left_hand"],
                                weight=np.tile([0.9, 0.4], (8, 1)))
    assert [(s, p) for s, _, p in hand_calls(predicted, 8)] == [("right", "left_hand")]
    assert [(s, p, w[0]) for s, w, p in hand_calls(predicted, 8, person="actor")] == [("right", "left_upper_arm", 0.9)]
    with pytest.raises(InputError, match="person must be"):
        hand_calls(plan, 8, person="partner")
    # whole over a window, however short; falling over 3 frames before and after it
    ramp = _ramp(np.array([0, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 0, 1], bool), 3)
    assert np.allclose(ramp, [0, 0, 0.25, 0.5, 0.75, 1, 1, 0.75, 0.5, 0.25, 0.5, 0.75, 1])


def test_track_touch_mode_is_checked():
    from remos_sim.errors import InputError

    with pytest.raises(InputError, match="touch"):
        TrackConfig(touch="always")


def test_cli_track_uses_the_planned_contacts(tmp_path, capsys):
    from remos_sim.cli import main
    from remos_sim.motion.clip import load_pair, save_pair

    clip = synth.generate_clip("handshake", 3)
    src = tmp_path / "hs.npz"
    save_pair(clip, src)
    assert main(["track", str(src), "-o", str(tmp_path / "a.npz"), "--quiet"]) == 0
    assert main(["track", str(src), "-o", str(tmp_path / "b.npz"), "--touch", "none", "--quiet"]) == 0
    a, b = load_pair(tmp_path / "a.npz"), load_pair(tmp_path / "b.npz")
    assert a.meta["history"][-1]["touch"] == "planned" and b.meta["history"][-1]["touch"] == "none"
    # the actor's targets are the same (a hand in the hand is the reactor's call); the reactor's differ
    # where the plan calls the hand (and over the ramp before it)
    assert np.array_equal(a.extras["actor_target_qpos"], b.extras["actor_target_qpos"])
    (c, *_) = clip_planned_contacts(clip)
    ra, rb = a.extras["reactor_target_qpos"], b.extras["reactor_target_qpos"]
    before = c.start - RetargetConfig().touch_ramp
    assert np.array_equal(ra[:before], rb[:before]) and not np.array_equal(ra[c.start:c.end], rb[c.start:c.end])
    assert np.array_equal(b.extras["reactor_target_qpos"], track(clip, TrackConfig()).target_qpos[1])
    out = tmp_path / "c.npz"
    assert main(["track", str(src), "-o", str(out), "--touch", "planned", "--backend", "mjwarp"]) == 2
    assert "error: --touch planned" in capsys.readouterr().err and not out.exists()


def test_a_touch_plan_of_the_guidance_retargets_as_the_planned_contacts(retargeted):
    seek = pytest.importorskip("remos_sim.guidance.seek")
    clip, kin, x, actor, plain, plan, aware = retargeted
    tp = seek.TouchPlan.from_contacts(clip.meta["contacts"], clip.num_frames)
    again = retarget(kin, x, touch=tp, partner=actor.positions)
    assert np.array_equal(again.qpos, aware.qpos)


def test_a_swapped_clip_plans_its_contacts_in_its_own_roles():
    from remos_sim.motion.augment import swap_roles

    clip = synth.generate_clip("push", 0)
    planned, swapped = clip_planned_contacts(clip), clip_planned_contacts(swap_roles(clip))
    assert planned and len(swapped) == len(planned)
    for a, b in zip(planned, swapped, strict=True):
        assert (a.hand.split(":")[0], b.hand.split(":")[0]) in (("actor", "reactor"), ("reactor", "actor"))
        assert a.hand.split(":")[1] == b.hand.split(":")[1] and a.other.split(":")[1] == b.other.split(":")[1]
        assert (a.start, a.end) == (b.start, b.end)


def test_eval_physics_tracks_contact_aware_on_the_touch_plan_as_the_pipeline():
    """``remos-sim eval --physics`` (cli.eval._reaction_physics) tracks each reaction on the --touch plan,
    through the tracker the pipeline uses (track_to_sim): the same reactor targets, bit for bit; a hand
    that misses by 10 cm then meets the partner (+-0.15 s: plain 0.51, contact-aware 1.0), and --touch none
    tracks plainly."""
    from remos_sim.cli.eval import _reaction_physics
    from remos_sim.physics.simfile import track_to_sim
    from remos_sim.sampling import touch_plan

    clip = synth.generate_clip("pull", 1)
    reactor = _moved_back(clip, 0.10)
    aware = _reaction_physics(True, "planned")(clip, reactor)
    plain = _reaction_physics(True, "none")(clip, reactor)
    assert aware["contact_recall_touch"] >= 0.9 and plain["contact_recall_touch"] <= 0.7
    assert aware["fell"] == 0.0 and aware["unstable"] == 0.0
    plan = touch_plan(clip, "planned")
    moved = clip.replace(reactor=reactor.astype(np.float32))
    sim, _ = track_to_sim(moved, touch=plan)
    direct = track_arrays([clip.actor, reactor.astype(np.float32)], clip.skeleton, clip.fps, touch=plan)
    assert np.array_equal(sim.extras["reactor_target_qpos"], direct.target_qpos[1])


def test_cli_track_retargets_a_sampled_reaction_onto_its_sampling_plan(tmp_path, capsys):
    """A reaction sampled with the predicted touch plan (its last sample record says so) is tracked by default
    onto that plan, as `remos-sim run` does: the same targets as ``--touch predicted`` and as the library's
    track with the predictor's plan; a clip without such a record keeps the planned contacts. A folder or the
    mjwarp backend refuse ``--touch predicted`` with one error line."""
    from remos_sim.cli import main
    from remos_sim.cli.track import sampled_touch
    from remos_sim.motion.clip import load_pair, save_pair
    from remos_sim.sampling import touch_plan

    clip = synth.generate_clip("handshake", 3)
    assert sampled_touch(clip) == "planned"
    sampled = clip.with_record("sample", touch="predicted", touch_pairs=["reactor:right_hand|actor:right_hand"])
    assert sampled_touch(sampled) == "predicted"
    assert sampled_touch(sampled.with_record("sample", touch="none")) == "planned"
    src = tmp_path / "reaction.npz"
    save_pair(sampled, src)
    assert main(["track", str(src), "-o", str(tmp_path / "a.npz"), "--quiet"]) == 0
    assert main(["track", str(src), "-o", str(tmp_path / "b.npz"), "--touch", "predicted", "--quiet"]) == 0
    a, b = load_pair(tmp_path / "a.npz"), load_pair(tmp_path / "b.npz")
    assert a.meta["history"][-1]["touch"] == "predicted"
    np.testing.assert_array_equal(a.extras["reactor_target_qpos"], b.extras["reactor_target_qpos"])
    want = track(clip, TrackConfig(), touch=touch_plan(clip, "predicted")).target_qpos
    np.testing.assert_array_equal(a.extras["reactor_target_qpos"], want[1])
    capsys.readouterr()
    for extra in (["--backend", "mjwarp"], []):
        where = tmp_path if not extra else src
        out = tmp_path / "c"
        assert main(["track", str(where), "-o", str(out), "--touch", "predicted", *extra]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: --touch predicted") and err.count("\n") == 1 and not out.exists()
