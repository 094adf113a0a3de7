"""The synthetic interaction generator: geometry checks on generated clips, determinism, the data
set layout, and that the data is not trivial (a copied, mirrored or frozen reactor is far off)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from remos_sim.capsules import body_capsules, segment_distance
from remos_sim.motion.clip import load_pair
from remos_sim.skeleton import SMPLH52
from remos_sim.synth import CHAINS, FAMILIES, V4_FAMILIES, SynthConfig, checks, generate_clip, realism, split_plan
from remos_sim.synth.body import sample_body
from remos_sim.synth.fingers import contact_curl, finger_joints, finger_segments
from remos_sim.synth.ik import two_bone_ik
from remos_sim.synth.scene import CONTACT_PARTS

SEEDS = (0, 1, 2)
MARGIN = 3  # frames (0.15 s at 20 fps) around a planned contact for the approach and the release


@pytest.fixture(scope="module")
def clips():
    return {(f, s): generate_clip(f, s) for f in FAMILIES for s in SEEDS}


@pytest.fixture(scope="module")
def every_clip(clips):
    """The 4 s clips of every family and 8 s chained scenes (two interactions each), for the invariants."""
    return {**clips, **{(f, s): generate_clip(f, s, SynthConfig(seconds=8.0)) for f in CHAINS for s in SEEDS}}


def test_families_registered_v4_first():
    old = ("handshake", "high_five", "push", "dance", "spar", "pull", "shadow_walk")
    assert V4_FAMILIES == old and FAMILIES[:7] == old  # append only: a family's index seeds its clips
    assert set(FAMILIES[7:]) == {"shoulder_touch", "handover", "hold_hands_walk"}
    assert SynthConfig().families == FAMILIES and SynthConfig(setup="v4").families == old


def test_clip_layout_and_meta(clips):
    for (fam, seed), c in clips.items():
        assert c.skeleton is SMPLH52 and not c.body_only and c.fps == 20.0
        assert c.actor.shape == c.reactor.shape == (80, 52, 3)
        assert c.meta["family"] == fam and c.meta["seed"] == seed
        for who in ("actor", "reactor"):  # heights drawn in [1.50, 1.95] m, then the upper body scaled
            assert 0.55 <= c.meta["params"][who]["upper_body_scale"] <= 1.05
            assert 1.20 <= c.meta["params"][who]["height_m"] <= 1.98
        for ct in c.meta["contacts"]:
            assert set(ct) == {"hand", "other", "start", "end", "kind"}
            assert 0 <= ct["start"] < ct["end"] <= 80
            assert ct["hand"].split(":")[0] != ct["other"].split(":")[0]
    with_contacts = {f for (f, _), c in clips.items() if c.meta["contacts"]}
    assert with_contacts == set(FAMILIES) - {"shadow_walk"}


def test_real_setup_scales_the_upper_body_and_keeps_legs_and_arms():
    # Same family stream, same bodies: the real setup's clip is the v4 body with its upper body's height
    # scaled (real skeletons vary there: CMU's BVH shoulders stand 0.30 m over the pelvis).
    names = SMPLH52.joint_names
    scales = []
    for fam, seed in (("handshake", 3), ("push", 4), ("hold_hands_walk", 5), ("shadow_walk", 6), ("dance", 7)):
        real, v4 = generate_clip(fam, seed), generate_clip(fam, seed, SynthConfig(setup="v4"))
        if real.meta["attempt"] != v4.meta["attempt"]:  # a redraw draws other bodies
            continue
        for who in ("actor", "reactor"):
            f = real.meta["params"][who]["upper_body_scale"]
            pr, pv = (realism.proportions(getattr(c, who), names) for c in (real, v4))
            assert pr.leg == pytest.approx(pv.leg, rel=1e-3) and pr.arm == pytest.approx(pv.arm, rel=1e-3)
            assert pr.shoulder_above_pelvis == pytest.approx(f * pv.shoulder_above_pelvis, rel=0.05), (fam, who)
            assert "upper_body_scale" not in v4.meta["params"][who]
            scales.append(f)
    assert len(scales) >= 6 and max(scales) - min(scales) > 0.1  # drawn, not fixed


def test_same_seed_same_arrays_different_seed_different_clip():
    a, b = generate_clip("handshake", 7), generate_clip("handshake", 7)
    assert np.array_equal(a.actor, b.actor) and np.array_equal(a.reactor, b.reactor)
    assert a.meta["contacts"] == b.meta["contacts"]
    c = generate_clip("handshake", 8)
    assert np.abs(a.actor - c.actor).mean() > 0.05 and np.abs(a.reactor - c.reactor).mean() > 0.05


def test_bone_lengths_constant(every_clip):
    for c in every_clip.values():
        for x in (c.actor, c.reactor):
            bl = SMPLH52.bone_lengths(x.astype(np.float64))
            assert np.abs(bl - bl[0]).max() < 1e-4


def test_feet_planted_on_the_ground(every_clip):
    moved = 0.0
    for c in every_clip.values():
        for x in (c.actor, c.reactor):
            assert checks.foot_sliding(x).max() < 0.005  # [m per frame] while in ground contact
            toes = x[:, list(SMPLH52.toes), 2]
            # The ball of the foot rests at the foot capsule's radius: its capsule touches z = 0.
            assert abs(toes.min() - 0.04) < 1e-4
            moved = max(moved, np.linalg.norm(x[-1, 0, :2] - x[0, 0, :2]))
    assert moved > 0.5  # people do walk


def test_no_penetration_outside_planned_contacts(every_clip):
    for (fam, _), c in every_clip.items():
        body = checks.penetration_outside_contacts(c.actor, c.reactor, c.meta["contacts"], margin=MARGIN)
        assert body.max() <= 0.01, fam
        full = checks.penetration_outside_contacts(c.actor, c.reactor, c.meta["contacts"], fingers=True, margin=MARGIN)
        # Finger capsules too; the sparring fists may graze a guard (see the notes).
        assert full.max() <= (0.02 if fam == "spar" else 0.01), fam


def test_hands_touch_during_contacts_and_not_outside(every_clip):
    for (fam, _), c in every_clip.items():
        near = np.zeros((c.num_frames, 2, 2), dtype=bool)
        for ct in c.meta["contacts"]:
            d = checks.contact_distance(c.actor, c.reactor, ct)
            assert d[ct["start"] : ct["end"]].max() < 0.02, (fam, ct)
            who, hand = ct["hand"].split(":")
            k = ("left", "right").index(hand.split("_")[0])
            near[max(0, ct["start"] - MARGIN - 1) : ct["end"] + MARGIN + 1, ("actor", "reactor").index(who), k] = True
            if ct["other"].endswith("_hand"):
                who2, hand2 = ct["other"].split(":")
                k2 = ("left", "right").index(hand2.split("_")[0])
                near[
                    max(0, ct["start"] - MARGIN - 1) : ct["end"] + MARGIN + 1, ("actor", "reactor").index(who2), k2
                ] = True
        h = checks.hand_to_partner(c.actor, c.reactor)
        assert h[~near].min() > (0.0 if fam == "spar" else 0.02), fam


def test_fingers_move_and_close_on_a_grasp(every_clip):
    for (fam, _), c in every_clip.items():
        for x in (c.actor, c.reactor):
            for k in range(2):
                w = SMPLH52.wrists[k]
                fingers = np.flatnonzero(SMPLH52.hand_wrist == w) + len(SMPLH52.body_indices)
                d = np.linalg.norm(x[:, fingers] - x[:, [w]], axis=-1)  # (N, 15) [m], rotation-free
                assert d.max(0).max() - d.min(0).min() > 0.0, fam
        for ct in c.meta["contacts"]:
            if ct["kind"] != "grasp":
                continue
            # A grasping hand's fingers rest on the partner's hand: touching, not passing through.
            who, hand = ct["hand"].split(":")
            x, y = (c.actor, c.reactor) if who == "actor" else (c.reactor, c.actor)
            side = hand.split("_")[0]
            part = checks._names_idx(CONTACT_PARTS[ct["other"].split(":")[1]])
            mid = (ct["start"] + ct["end"]) // 2
            per_finger = [
                checks.surface_distance(
                    x[mid : mid + 1],
                    y[mid : mid + 1],
                    checks._names_idx([f"{side}_{f}2", f"{side}_{f}3", f"{side}_{f}_tip"]),
                    part,
                ).min()
                for f in ("index", "middle", "pinky", "ring", "thumb")
            ]
            assert sum(-0.005 < d < 0.006 for d in per_finger) >= 3, (fam, ct, per_finger)


def _mpjpe(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b, axis=-1).mean())


def test_trivial_reactors_are_far_from_the_real_one(clips):
    """A reactor that copies the actor (placed at the real reactor's mean position), mirrors it across
    the plane between them, or holds its own mean pose is far from the generated reactor."""
    errs = {"copy": [], "mirror": [], "hold": []}
    mirror = np.asarray(SMPLH52.mirror)
    for c in clips.values():
        a, r = c.actor.astype(np.float64), c.reactor.astype(np.float64)
        shift = r[:, 0].mean(0) - a[:, 0].mean(0)
        shift[2] = 0.0
        errs["copy"].append(_mpjpe(a + shift, r))
        mid = 0.5 * (a[:, 0].mean(0) + r[:, 0].mean(0))
        n = np.append((r[:, 0].mean(0) - a[:, 0].mean(0))[:2], 0.0)
        n /= np.linalg.norm(n)
        refl = a - 2.0 * ((a - mid) @ n)[..., None] * n
        errs["mirror"].append(_mpjpe(refl[:, mirror], r))
        errs["hold"].append(_mpjpe(np.broadcast_to(r.mean(0), r.shape), r))
    means = {k: float(np.mean(v)) for k, v in errs.items()}
    # Oracle placements included, the best trivial reactor is still off by more than 10 cm per joint.
    assert min(means.values()) > 0.10, means


@pytest.mark.slow
def test_segment_distance_matches_dense_sampling():
    rng = np.random.default_rng(3)
    p0, p1, q0, q1 = (rng.normal(size=(500, 3)) for _ in range(4))
    p1[:50] = p0[:50]  # point-like segments
    q1[50:100] = q0[50:100] + 1e-3 * rng.normal(size=(50, 3))
    q1[100:150] = q0[100:150] + (p1 - p0)[100:150]  # parallel
    d = segment_distance(p0, p1, q0, q1)
    s = np.linspace(0, 1, 401)
    P = p0[:, None] + s[None, :, None] * (p1 - p0)[:, None]
    Q = q0[:, None] + s[None, :, None] * (q1 - q0)[:, None]
    ref = np.linalg.norm(P[:, :, None] - Q[:, None], axis=-1).min((1, 2))
    # The closed form is never above the sampled minimum, and below it by at most the sampling step.
    assert np.all(d <= ref + 1e-12) and np.all(ref - d < 0.02)


def test_two_bone_ik_exact_lengths_and_reach():
    rng = np.random.default_rng(0)
    root = rng.normal(size=(1000, 3))
    target = root + rng.normal(size=(1000, 3)) * 0.4
    pole = rng.normal(size=(1000, 3))
    mid, end = two_bone_ik(root, target, pole, 0.3, 0.25)
    np.testing.assert_allclose(np.linalg.norm(mid - root, axis=-1), 0.3, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(end - mid, axis=-1), 0.25, atol=1e-12)
    dist = np.linalg.norm(target - root, axis=-1)
    ok = (dist < 0.999 * 0.55) & (dist > 0.06)
    np.testing.assert_allclose(end[ok], target[ok], atol=1e-12)
    # The middle joint bends toward the pole side of the limb.
    u = (target - root) / dist[:, None]
    v = pole - np.sum(pole * u, -1, keepdims=True) * u
    assert np.all(np.sum((mid - root) * v, -1)[ok] > 0)


def test_contact_curl_touches_without_passing_through():
    """Fingers closing over a bar in front of the palm stop on its surface."""
    body = sample_body(np.random.default_rng(1))
    M = 16
    wrist = np.zeros((M, 3))
    frame = np.broadcast_to(np.eye(3), (M, 3, 3))  # e1 = x along the hand, e3 = z palm normal
    radius = 0.02
    zs = np.linspace(0.035, 0.08, M)  # a bar across the fingers (along y), above the palm
    bar_a = np.stack([np.full(M, 0.13), np.full(M, -0.2), zs], -1)[:, None]
    bar_b = np.stack([np.full(M, 0.13), np.full(M, 0.2), zs], -1)[:, None]
    want = np.full((M, 5), 1.0)
    spread = np.zeros(M)
    curl = contact_curl(wrist, frame, body, want, spread, bar_a, bar_b, np.array([radius]), gap=0.0)
    j = finger_joints(wrist, frame, body, curl, spread)
    s, e, r = finger_segments(j)
    d = segment_distance(s[:, :4, :, None], e[:, :4, :, None], bar_a[:, None, None], bar_b[:, None, None])[..., 0]
    sd = (d - r[None, :4] - radius).min(-1)  # (M, 4) long fingers' surface distance to the bar
    stopped = curl[:, :4] < 1.0
    assert stopped.any()
    assert np.all(np.abs(sd[stopped]) < 5e-3)  # resting on the bar (within 5 mm: the sweep is interpolated)
    assert np.all(curl[:, :4] > 0.05)  # and they did close


def test_split_seed_ranges_disjoint():
    plan = split_plan(100, FAMILIES, seed=3)
    by = {sp: {s for p, _, s in plan if p == sp} for sp in ("train", "val", "test")}
    assert [len(by[k]) for k in ("train", "val", "test")] == [80, 10, 10]
    assert all(0 <= s < 1_000_000 for s in by["train"])
    assert all(1_000_000 <= s < 2_000_000 for s in by["val"])
    assert all(2_000_000 <= s < 3_000_000 for s in by["test"])


def test_cli_writes_dataset(cli, tmp_path):
    out = tmp_path / "ds"
    code, _, err = cli(
        "synth",
        "-o",
        out,
        "--clips",
        "6",
        "--seconds",
        "3",
        "--families",
        "handshake",
        "push",
        "--workers",
        "1",
        "--quiet",
        "--preview",
        tmp_path / "p.png",
    )
    assert code == 0, err
    index = json.loads((out / "dataset.json").read_text())
    assert index["clips"] == {"train": 4, "val": 1, "test": 1} and index["skeleton"] == "smplh52"
    files = sorted(p.name for p in (out / "train").glob("*.npz"))
    assert files == sorted(index["files"]["train"]) and files[0].startswith(("handshake_", "push_"))
    clip = load_pair(out / "val" / index["files"]["val"][0])
    assert clip.meta["family"] in ("handshake", "push") and clip.num_frames == 60
    assert (tmp_path / "p.png").stat().st_size > 1000
    # An existing data set is not overwritten without --overwrite.
    code, _, err = cli("synth", "-o", out, "--clips", "6", "--seconds", "3", "--families", "handshake", "--quiet")
    assert code == 2 and err.startswith("error:") and "--overwrite" in err


@pytest.mark.parametrize(
    "args, words",
    [
        (("--families", "tango"), "unknown family"),
        (("--clips", "0"), "positive"),
        (("--seconds", "1.0", "--families", "handshake"), "at least"),
        (("--fps", "0"), "fps"),
        (("--setup", "v5"), "--setup"),
        (("--setup", "v4", "--families", "handover"), "not in the v4 setup"),
    ],
)
def test_cli_bad_arguments(cli, tmp_path, args, words):
    out = tmp_path / "bad"
    code, _, err = cli("synth", "-o", out, "--quiet", *args)
    assert code == 2 and err.startswith("error:") and words in err and "Traceback" not in err
    assert not out.exists() or not any(out.rglob("*.npz"))


def test_cli_setup_v4_writes_the_v4_clips(cli, tmp_path):
    out = tmp_path / "v4"
    code, _, err = cli("synth", "-o", out, "--clips", "3", "--setup", "v4", "--split", "test", "--workers", "1",
                       "--quiet")
    assert code == 0, err
    index = json.loads((out / "dataset.json").read_text())
    assert index["setup"] == "v4" and index["families"] == list(V4_FAMILIES)
    first = load_pair(out / "test" / index["files"]["test"][0])
    want = generate_clip("handshake", 2_000_000, SynthConfig(setup="v4"))
    assert np.array_equal(first.actor, want.actor) and np.array_equal(first.reactor, want.reactor)


def test_cli_preview(cli, tmp_path):
    png = tmp_path / "sheet.png"
    code, out, err = cli("synth-preview", "-o", png, "--families", "high_five", "dance", "--frames", "3")
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = cli("synth-preview", "-o", png, "--families", "nope")
    assert code == 2 and err.startswith("error:")


def test_capsule_table_is_the_shared_one():
    # The generator measures with the project's capsule table, not a private copy.
    from remos_sim.synth.scene import CONTACT_PARTS

    names = set(body_capsules(SMPLH52).names)
    assert all(set(v) <= names for v in CONTACT_PARTS.values())


def _spearman(x, y) -> float:
    rx, ry = np.argsort(np.argsort(x)), np.argsort(np.argsort(y))
    return float(np.corrcoef(rx, ry)[0, 1])


def test_reaction_follows_the_action():
    """The reactor's response is readable from the actor's motion: a harder push (a longer lunge of
    the actor) sends the reactor further back; the offered or raised hand decides the reactor's hand."""
    lunge, stagger = [], []
    for s in range(12):
        c = generate_clip("push", s, SynthConfig(setup="v4"))  # no walk in or out around the push
        a, r = c.actor[:, 0, :2], c.reactor[:, 0, :2]
        lunge.append(np.linalg.norm(a[-1] - a[0]))
        stagger.append(np.linalg.norm(r[-1] - r[0]))
    assert _spearman(lunge, stagger) > 0.6
    for s in range(6):
        c = generate_clip("handshake", s)
        hands = {ct["hand"] for ct in c.meta["contacts"]}
        side = c.meta["params"]["handshake"]["hand"]
        assert hands == {f"actor:{side}_hand", f"reactor:{side}_hand"}
        c = generate_clip("high_five", s)
        for ct in c.meta["contacts"]:
            if ct["hand"].startswith("actor"):
                # Face to face, the actor's right hand meets the reactor's left.
                assert ct["hand"].split("_")[0].endswith("right") == ct["other"].split(":")[1].startswith("left")


def test_dataset_is_the_same_with_one_or_two_workers(tmp_path):
    from remos_sim.synth import generate_dataset

    for w in (1, 2):
        generate_dataset(
            tmp_path / f"w{w}", 4, config=SynthConfig(seconds=2.5), families=("push", "spar"), split="train", workers=w
        )
    names = sorted(p.name for p in (tmp_path / "w1" / "train").glob("*.npz"))
    assert len(names) == 4
    for n in names:
        a, b = load_pair(tmp_path / "w1" / "train" / n), load_pair(tmp_path / "w2" / "train" / n)
        assert np.array_equal(a.actor, b.actor) and np.array_equal(a.reactor, b.reactor)


# Clips the tracking survey found infeasible before the feasibility pass (physics notes, test split):
# dance underarm turns pivoting the hips 237-283 degrees over a planted foot, spar dodges at 3.2-3.5 g
# sideways, a pelvis jump of 11.9 g (shadow_walk), a kneel-and-rise (handshake) and a 1.2 g start of
# a short walk (high five).
FORMERLY_INFEASIBLE = (
    ("dance", 2000003),
    ("dance", 2000017),
    ("spar", 2000004),
    ("spar", 2000011),
    ("spar", 2000018),
    ("spar", 2000046),
    ("shadow_walk", 2000272),
    ("handshake", 2000014),
    ("high_five", 2000092),
)
MAX_HORIZONTAL_G = 1.0  # pelvis, 3-frame window: what friction (mu ~ 1) can give
MAX_DOWN_G = 1.0  # pelvis: with only the floor to push on nothing pulls down faster than gravity
MAX_UP_G = 3.0  # pelvis: no spikes (the glitch was 11.9 g)
MAX_TWIST_DEG = 90.0  # hips against a planted foot: beyond this no hip and knee can turn


def test_motion_is_physically_feasible(every_clip):
    v4 = SynthConfig(setup="v4")
    todo = {**every_clip, **{(f, s): generate_clip(f, s, v4) for f, s in FORMERLY_INFEASIBLE}}
    for (fam, seed), c in todo.items():
        for who, x in (("actor", c.actor), ("reactor", c.reactor)):
            horiz, vert = checks.pelvis_acceleration(x, c.fps)
            assert horiz.max() < MAX_HORIZONTAL_G * checks.G, (fam, seed, who, horiz.max() / checks.G)
            assert -vert.min() < MAX_DOWN_G * checks.G, (fam, seed, who, vert.min() / checks.G)
            assert vert.max() < MAX_UP_G * checks.G, (fam, seed, who, vert.max() / checks.G)
            assert np.degrees(checks.planted_twist(x)) < MAX_TWIST_DEG, (fam, seed, who)
            # A pelvis never sinks to a kneel: it stays above 70 % of its standing height.
            assert x[:, 0, 2].min() > 0.7 * x[:, 0, 2].max(), (fam, seed, who)


def test_feasibility_measures_catch_infeasible_motion():
    # A 0.18 m sideways shift in 0.1 s (two frames, smoothstep) is 0.5 * 0.18 m * 400 / s^2 = 3.7 g at
    # 20 fps; a 180-degree hip turn over fixed feet is pi; dropping the pelvis 0.1 m in one frame is a spike.
    c = generate_clip("handshake", 0, SynthConfig(setup="v4"))
    x = c.actor.astype(np.float64).copy()
    n = np.arange(len(x)) / c.fps
    u = np.clip((n - 1.0) / 0.1, 0, 1)
    shifted = x + (0.18 * (3 * u**2 - 2 * u**3))[:, None, None] * np.array([0.0, 1.0, 0.0])
    assert checks.pelvis_acceleration(shifted, c.fps)[0].max() > 3.5 * checks.G
    # Rotating the whole person would turn the feet with it: turn only the hips about the pelvis.
    twisted = x.copy()
    for j in ("left_hip", "right_hip"):
        d = x[:, SMPLH52.index(j)] - x[:, 0]
        twisted[:, SMPLH52.index(j), :2] = x[:, 0, :2] - d[:, :2] * (n >= 1.0)[:, None] + d[:, :2] * (n < 1.0)[:, None]
    assert np.degrees(checks.planted_twist(twisted)) > 170.0
    dropped = x.copy()
    dropped[40:, 0, 2] -= 0.1
    assert -checks.pelvis_acceleration(dropped, c.fps)[1].min() > 3 * checks.G


# sha256 (first 16 hex digits) of actor + reactor float32 bytes of 4 s clips made by the generator
# before the real setup existed (main at 9b80799, the generator of data/synth_v4 and models/remos-synth).
V4_HASHES = {
    "handshake:0": "d6e1534a89e7eee9",
    "handshake:2000003": "dace14465765b7e6",
    "high_five:0": "c936c4e642cb8852",
    "high_five:2000003": "7ab17ec5c512dbae",
    "push:0": "e5e8ccd19d73f5cf",
    "push:2000003": "7604a7f460cddfe6",
    "dance:0": "b97c77648e3f4219",
    "dance:2000003": "013c850608f13826",
    "spar:0": "86cecfe73fe7a2f5",
    "spar:2000003": "dc78877dce019a25",
    "pull:0": "28385c4796daed28",
    "pull:2000003": "de56ea0f49d65c00",
    "shadow_walk:0": "3a593325b907e39b",
    "shadow_walk:2000003": "40f0d4c1b4d12e06",
}


def _hashed_clips(table: dict, config: SynthConfig):
    """Yields each clip of `table` ("family:seed" -> hash) and whether its arrays hash to the entry."""
    import hashlib

    for key, want in table.items():
        fam, seed = key.split(":")
        c = generate_clip(fam, int(seed), config)
        got = hashlib.sha256(np.ascontiguousarray(c.actor).tobytes() + np.ascontiguousarray(c.reactor).tobytes())
        yield key, c, got.hexdigest()[:16] == want


def test_v4_setup_reproduces_the_shipped_generator_bit_for_bit():
    for key, c, same in _hashed_clips(V4_HASHES, SynthConfig(seconds=4.0, setup="v4")):
        assert same, key
        assert "setup" not in c.meta["params"] and c.meta["history"][-1]["setup"] == "v4"
    # A v4 data set draws the seven old families in turn, as data/synth_v4 did.
    assert [f for _, f, _ in split_plan(9, SynthConfig(setup="v4").families)][:8] == [*V4_FAMILIES, "handshake"]


STAGED = [f for f in FAMILIES if f != "shadow_walk"]


def _setup(c) -> dict:
    return c.meta["params"]["setup"]


def test_real_setup_is_recorded_and_both_persons_walk(clips):
    """In the real setup both persons' pelvis paths move: each walks in, stays or leaves; the walker
    (or walkers) cover the start gap; across clips the reactor walks in as often as the actor does."""
    walked = {"actor": 0, "reactor": 0}
    for (fam, _), c in clips.items():
        if fam == "shadow_walk":
            assert "setup" not in c.meta["params"]
            continue
        st = _setup(c)
        assert st["setup"] == "real" and st["walkers"] in ("both", "actor", "reactor")
        for k, who in enumerate(("actor", "reactor")):
            x = (c.actor, c.reactor)[k][:, 0, :2].astype(np.float64)
            i1 = int(round(st[who]["arrive_s"] * c.fps))  # the core may begin in its last steps
            path_in = np.linalg.norm(np.diff(x[: i1 + 1], axis=0), axis=-1).sum()
            if st[who]["walk_m"] > 0.2:
                assert path_in > 0.5 * st[who]["walk_m"], (fam, who, path_in, st[who])
                walked[who] += 1
            assert st[who]["leave"] in ("stay", "step_back", "turn_away", "walk_past")
        gap = np.linalg.norm(c.actor[0, 0, :2] - c.reactor[0, 0, :2])
        assert gap == pytest.approx(st["start_gap_m"], abs=1e-3)
    assert walked["actor"] >= 5 and walked["reactor"] >= 5, walked


def test_real_setup_spans_start_gaps_headings_arrivals_and_leaves():
    from remos_sim.synth.staging import START_GAP, draw_staging

    rng = np.random.default_rng(0)
    draws = [draw_staging(rng, 8.0, 2.2) for _ in range(300)]
    gaps = np.array([d.start_gap_m for d in draws])
    assert gaps.min() >= 0.999 * START_GAP[0] and gaps.min() < 1.2 and gaps.max() > 3.6 and gaps.max() <= START_GAP[1]
    heads = np.array([a.heading_rad for d in draws for a in d.approach])
    assert heads.min() < -2.5 and heads.max() > 2.5  # the one who waits may start facing away
    walking = np.array([a.heading_rad for d in draws for a in d.approach if a.walk_m > 0])
    assert walking.min() < -1.5 and walking.max() > 1.5  # walkers start off their line and turn
    first = [int(d.approach[0].arrive_s > d.approach[1].arrive_s) for d in draws if d.walkers == "both"]
    assert 0.2 < np.mean(first) < 0.8  # either may arrive first
    assert {lv.mode for d in draws for lv in d.leave} == {"stay", "step_back", "turn_away", "walk_past"}
    assert max(max(a.walk_m for a in d.approach) for d in draws) > 2.0
    # In the clips themselves (8 s), the start gap and the start headings off the partner span too.
    cs = [generate_clip(f, s, SynthConfig(seconds=8.0)) for f in ("handshake", "handover") for s in range(4)]
    got = np.array([_setup(c)["start_gap_m"] for c in cs])
    assert got.min() >= 0.95 and got.max() > 2.5, got
    off = np.array([_setup(c)[w]["start_heading_off_partner_rad"] for c in cs for w in ("actor", "reactor")])
    assert np.abs(off).max() > 1.5 and off.min() < -0.5 and off.max() > 0.5, off


# sha256 (first 16 hex digits) of actor + reactor of 4 s real clips: chains leave the ten families' clips as
# they were. Changed on purpose by the handshake stance (handshake:0) and then by the upper-body scale of the
# real setup's bodies (all four; issue 19), then by the heel pivot of its turning feet and the walk past the
# partner among the leaves (all four): a change here is a new data set, retrain on it.
REAL_HASHES = {
    "handshake:0": "20aecf8fd643a3d6",
    "dance:2000003": "2b6b6a6a32d29e68",
    "handover:1000008": "ac590380fcdd293e",
    "hold_hands_walk:5": "b5ffcda29b9386ad",
}


def test_real_setup_pivots_its_feet_on_the_heels(monkeypatch):
    """A turning foot lifts its ball and pivots on the heel, which stays on the floor: on the humanoid's box
    soles (6 cm behind the ankle) no frame sinks. Pivoting about the ankle (heel 0, as before) dips the
    heel 7.3-8.3 mm in these clips; the ankle then only rises, its path on the floor is the same."""
    from remos_sim.physics.plausibility import ground_penetration_mm
    from remos_sim.synth.families import _common

    def dips(c):
        return [float(ground_penetration_mm(np.asarray(x, np.float64), c.skeleton).max()) for x in (c.actor, c.reactor)]

    ankles = list(SMPLH52.ankles)
    for fam, seed in (("handshake", 0), ("handshake", 1), ("high_five", 0)):
        heel = generate_clip(fam, seed)
        with monkeypatch.context() as m:
            m.setattr(_common, "REAL_HEEL", 0.0)
            ankle = generate_clip(fam, seed)
        assert max(dips(heel)) < 0.5 and max(dips(ankle)) > 5.0, (fam, seed, dips(heel), dips(ankle))
        for a, b in ((heel.actor, ankle.actor), (heel.reactor, ankle.reactor)):
            np.testing.assert_allclose(a[:, ankles, :2], b[:, ankles, :2], atol=1e-6)
            rise = a[:, ankles, 2] - b[:, ankles, 2]
            assert rise.min() > -1e-6 and rise.max() < 0.012


def test_real_4s_clips_unchanged():
    for key, _, same in _hashed_clips(REAL_HASHES, SynthConfig(seconds=4.0)):
        assert same, key
    assert SynthConfig().families == FAMILIES  # a 4 s data set draws no chained scene


def test_real_setup_deterministic_per_seed_and_core_shared_with_v4():
    for fam in ("shoulder_touch", "handover", "hold_hands_walk"):
        a, b = generate_clip(fam, 3), generate_clip(fam, 3)
        assert np.array_equal(a.actor, b.actor) and np.array_equal(a.reactor, b.reactor)
        assert a.meta["params"] == b.meta["params"] and a.meta["contacts"] == b.meta["contacts"]
    # The staging draws from its own stream: the bodies are those v4 draws for the seed (upper body scaled).
    r, v = generate_clip("push", 5), generate_clip("push", 5, SynthConfig(setup="v4"))
    if r.meta["attempt"] == v.meta["attempt"] == 0:
        for key in ("leg_m", "arm_m", "shoulder_width_m"):
            assert r.meta["params"]["actor"][key] == v.meta["params"]["actor"][key]


def test_long_scenes_fill_the_clip():
    """8 s scenes: an approach, the interaction, and a leave, each person's own."""
    c = generate_clip("handshake", 1, SynthConfig(seconds=8.0))
    assert c.num_frames == 160
    st = _setup(c)
    assert st["core_start_s"] > 0.5 and st["core_start_s"] + st["core_seconds"] < 8.0
    assert any(st[w]["leave"] != "stay" for w in ("actor", "reactor"))
    end = max(ct["end"] for ct in c.meta["contacts"]) / c.fps
    assert end < 8.0 - 0.5


def _lateral(c, who: str) -> np.ndarray:
    """(N,) the neck's sideways offset from the pelvis [m] of `who`, + toward its left."""
    x = getattr(c, who).astype(np.float64)
    hips = x[:, SMPLH52.index("left_hip"), :2] - x[:, SMPLH52.index("right_hip"), :2]
    left = hips / np.linalg.norm(hips, axis=-1, keepdims=True)
    return np.sum((x[:, SMPLH52.index("neck"), :2] - x[:, 0, :2]) * left, -1)


def test_shoulder_touch_not_trivial():
    """The hand lands on the shoulder across from it (face to face, the same side of the world), and the
    reactor's trunk gives toward the touched side a lag after the touch."""
    for s in range(5):
        c = generate_clip("shoulder_touch", s)
        p = c.meta["params"]["shoulder_touch"]
        ct = c.meta["contacts"][0]
        assert ct["hand"] == f"actor:{p['hand']}_hand" and ct["other"] == f"reactor:{p['shoulder']}_upper_arm"
        assert p["hand"] != p["shoulder"]
        lat = _lateral(c, "reactor")
        first = min(x["start"] for x in c.meta["contacts"])
        last = max(x["end"] for x in c.meta["contacts"])
        give = lat[last - 4 : last].mean() - lat[first : first + 2].mean()
        assert give * (1.0 if p["shoulder"] == "left" else -1.0) > 0.002, (s, give)


def test_handover_not_trivial():
    """The reactor reaches only after the actor holds out its hand, with the hand on the same side of
    the world, and keeps its hand closed (it holds the object) after the actor lets go."""
    for s in range(5):
        c = generate_clip("handover", s)
        cts = c.meta["contacts"]
        giver = next(x for x in cts if x["hand"].startswith("actor"))
        ka = ("left", "right").index(giver["hand"].split(":")[1].split("_")[0])
        kb = ("left", "right").index(giver["other"].split(":")[1].split("_")[0])
        assert ka != kb
        za = c.actor[:, SMPLH52.wrists[ka], 2]
        zb = c.reactor[:, SMPLH52.wrists[kb], 2]
        s0 = giver["start"]
        rise_a = int(np.flatnonzero(za > za[:s0].min() + 0.05)[0])
        rise_b = int(np.flatnonzero(zb > zb[:s0].min() + 0.05)[0])
        assert rise_b > rise_a, (s, rise_a, rise_b)
        # Fingertips nearer the wrist (a closed hand) after the release than before the reach.
        w = SMPLH52.wrists[kb]
        fingers = np.flatnonzero(SMPLH52.hand_wrist == w) + len(SMPLH52.body_indices)
        reach = np.linalg.norm(c.reactor[:, fingers] - c.reactor[:, [w]], axis=-1).mean(1)
        last = min(c.num_frames - 1, giver["end"] + 15)
        assert reach[last] < reach[max(0, s0 - 12)] - 0.005, s


def test_hold_hands_walk_not_trivial():
    """Side by side, hand in hand: the reactor starts walking after the actor, walks as far, and the
    two stay side by side while holding (the core alone: no staged walk in or out to tell apart)."""
    lead, ratio = [], []
    for s in range(5):
        c = generate_clip("hold_hands_walk", s, SynthConfig(seconds=6.0, setup="v4"))  # no walk in or out
        p = c.meta["params"]["hold_hands_walk"]
        ct = c.meta["contacts"][0]
        a = c.actor[:, 0, :2].astype(np.float64)
        b = c.reactor[:, 0, :2].astype(np.float64)
        seg = slice(ct["start"], ct["end"])
        gap = np.linalg.norm(a[seg] - b[seg], axis=-1)
        assert 0.4 < gap.min() and gap.max() < 1.0, (s, gap.min(), gap.max())
        va = np.linalg.norm(np.diff(a[seg], axis=0), axis=-1).cumsum()
        vb = np.linalg.norm(np.diff(b[seg], axis=0), axis=-1).cumsum()
        if p["walk_m"] > 0.3:
            go = lambda v: int(np.flatnonzero(v > 0.1)[0])  # noqa: E731
            lead.append(go(vb) - go(va))
            ratio.append(vb[-1] / va[-1])
    assert len(lead) >= 3 and np.mean(lead) > 0 and min(lead) >= 0, lead
    assert 0.8 < min(ratio) and max(ratio) < 1.25, ratio


def test_realism_measures_on_the_cmu_pair(shared_data):
    """The CMU pair's README: root gap about 1.98 m -> 0.74 m; both walk (about 1 m/s)."""
    from remos_sim.motion.convert import ConvertConfig, convert_bvh

    d = shared_data / "cmu_pairs"
    c = convert_bvh(d / "18_01.bvh", d / "19_01.bvh", config=ConvertConfig(fps=20.0))
    names = c.skeleton.joint_names
    m = realism.meeting(c.actor, c.reactor, c.fps, names)
    assert m.start_gap == pytest.approx(1.98, abs=0.1) and m.meet_gap == pytest.approx(0.74, abs=0.03)
    for x in (c.actor, c.reactor):
        g = realism.person_gait(x, c.fps, names)
        assert 0.8 < g.speed < 1.4 and 0.0 < g.pelvis_bob < 0.05 and 0.05 < g.arm_swing < 0.5
    # They meet off each other's axis (a right-hand shake: B stands to A's right), then part:
    # A turns his hips away and walks on, B moves off still half facing A.
    assert m.meet_ahead == pytest.approx(0.67, abs=0.03) and m.meet_side == pytest.approx(-0.41, abs=0.03)
    assert m.leave == ("turn_away", "step_back")
    # The hands meet low, the arms hanging steeply; the BVH trunk is short (shoulders 0.30 m over the pelvis,
    # SMPL-H's 0.46 m: the real setup's upper-body scale reaches it).
    assert m.offer_drop == pytest.approx((0.76, 0.75), abs=0.02)
    for x, want in ((c.actor, 0.30), (c.reactor, 0.31)):
        pr = realism.proportions(x, names)
        assert pr.shoulder_above_pelvis == pytest.approx(want, abs=0.01) and 0.45 < pr.arm < 0.55 and 0.8 < pr.leg < 0.9


def test_realism_names_each_leave_as_the_staging_drew_it():
    """8 s scenes play each leave out: the measured leave is the drawn one (a person's facing is its
    hips' left turned clockwise: a sign slip would swap "step_back" and "turn_away")."""
    seen = set()
    for s in range(6):
        c = generate_clip("handover", s, SynthConfig(seconds=8.0))
        drawn = tuple(_setup(c)[w]["leave"] for w in ("actor", "reactor"))
        assert realism.meeting(c.actor, c.reactor, c.fps, SMPLH52.joint_names).leave == drawn, s
        seen.update(drawn)
    assert seen == {"stay", "step_back", "turn_away", "walk_past"}


def test_a_walk_past_passes_the_partner_and_comes_no_closer():
    """A person who walks past its partner after the interaction (with 1.5 s of the clip left) goes on past
    where the partner stood (the measured leave is "walk_past"), at least 0.8 m on, and the two pelvises come
    at most 4 cm closer than at the leave's start (measured: 0-3 cm): it veers off to pass, it does not walk
    into the partner."""
    seen = 0
    for s in range(20):
        c = generate_clip("handshake", s, SynthConfig(seconds=8.0))
        st = _setup(c)
        walkers = [k for k, w in enumerate(("actor", "reactor")) if st[w]["leave"] == "walk_past"]
        if not walkers or max(st[w]["leave_s"] for w in ("actor", "reactor")) > 6.5:
            continue  # a leave that the clip's end cuts short
        seen += 1
        m = realism.meeting(c.actor, c.reactor, c.fps, SMPLH52.joint_names)
        gap = np.linalg.norm(c.actor[:, 0, :2] - c.reactor[:, 0, :2], axis=-1)
        i = int(min(st[w]["leave_s"] for w in ("actor", "reactor")) * c.fps)
        assert gap[i:].min() > gap[i] - 0.04, (s, gap[i], gap[i:].min())
        for k in walkers:
            assert m.leave[k] == "walk_past", (s, k, m.leave)
            x = (c.actor, c.reactor)[k][:, 0, :2]
            assert np.linalg.norm(x[-1] - x[i]) > 0.8, s
    assert seen >= 5, seen


def test_real_handshakes_stand_aside_toward_the_offered_hand():
    """The real stance: the partner stands 0.57-0.8 m ahead of the actor and aside toward the offered
    hand (to the actor's right for a right-hand shake: CMU 18/19 meet 0.67 m ahead, 0.41 m aside),
    the sideways offset spanning face to face through a passing shake. v4 stays on the axis."""
    side, ahead = [], []
    for s in range(16):
        c = generate_clip("handshake", s, SynthConfig(seconds=4.0))
        m = realism.meeting(c.actor, c.reactor, c.fps, SMPLH52.joint_names)
        hand = c.meta["params"]["handshake"]["hand"]
        assert np.sign(c.meta["params"]["handshake"]["stance_side_m"]) == (-1 if hand == "right" else 1)
        side.append(m.meet_side * (-1 if hand == "right" else 1))
        ahead.append(m.meet_ahead)
    side, ahead = np.array(side), np.array(ahead)
    assert side.min() > -0.05 and side.min() < 0.15 and side.max() > 0.4, side.round(2)
    assert 0.5 < ahead.min() and ahead.max() < 0.95, ahead.round(2)
    v4 = generate_clip("handshake", 0, SynthConfig(seconds=4.0, setup="v4"))
    assert v4.meta["params"]["handshake"]["stance_side_m"] == 0.0


def test_realism_gait_of_a_planned_walk():
    """A walker's measured cadence and step length match its planned footsteps (the gait planner's
    landings: a foot's stance flag turning on) within 20 %."""
    names = SMPLH52.joint_names
    checked = 0
    for s in range(8):
        c = generate_clip("shadow_walk", s, SynthConfig(setup="v4", seconds=6.0))
        x = c.actor.astype(np.float64)
        g = realism.person_gait(x, c.fps, names)
        if not np.isfinite(g.cadence):
            continue  # a slow shadow walk: no frames over the walking speed
        strikes = realism.foot_strikes(x, c.fps, names)
        assert all(k0 != k1 for (_, k0), (_, k1) in zip(strikes[:-1], strikes[1:], strict=True))
        # Planned landings: the ankle back at its stance height after a swing.
        z = x[:, list(SMPLH52.ankles), 2]
        planted = z < z.min(0) + 1e-3
        lands = sorted(int(i) + 1 for k in range(2) for i in np.flatnonzero(~planted[:-1, k] & planted[1:, k]))
        gaps = np.diff(lands) / c.fps
        assert g.cadence == pytest.approx(60.0 / np.median(gaps[gaps < 1.2]), rel=0.2), s
        checked += 1
    assert checked >= 2
