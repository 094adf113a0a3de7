"""Chained scenes (remos_sim.synth.chain): two interactions in one clip, each with its planned contacts,
a transition between them, recorded in meta_json, deterministic per seed. The invariants every clip
keeps (bones, planted feet, hands on their planned parts, no overlap outside them, feasible pelvis
and hips) are held over the chains by tests/test_synth.py's `every_clip` fixture."""

from __future__ import annotations

import numpy as np
import pytest

from remos_sim.errors import InputError
from remos_sim.skeleton import SMPLH52
from remos_sim.synth import CHAINS, FAMILIES, SynthConfig, checks, generate_clip, min_seconds
from remos_sim.synth.chain import TRANSITION_S, split

SEEDS = (3, 4)
EIGHT = SynthConfig(seconds=8.0)


@pytest.fixture(scope="module")
def chained():
    return {(f, s): generate_clip(f, s, EIGHT) for f in CHAINS for s in SEEDS}


def _hips_yaw(x: np.ndarray) -> np.ndarray:
    """(N,) facing direction [rad] of a person (N, 52, 3): perpendicular to its hips, to its front."""
    d = x[:, SMPLH52.index("left_hip"), :2] - x[:, SMPLH52.index("right_hip"), :2]
    return np.arctan2(d[:, 1], d[:, 0]) - np.pi / 2


def _angle(a, b) -> np.ndarray:
    return np.abs(np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b)))))


def test_both_interactions_contacts_present_and_recorded(chained):
    for (name, seed), c in chained.items():
        first, second = split(name)
        m = c.meta
        assert m["family"] == name and m["families"] == [first, second] and c.num_frames == 160
        assert first in m["params"] and second in m["params"]
        ch = m["params"]["setup"]["chain"]
        assert ch["families"] == [first, second]
        assert TRANSITION_S[0] - 1e-3 <= ch["transition_s"] <= TRANSITION_S[1] + 1e-3
        assert ch["first_core_start_s"] + ch["first_core_seconds"] == pytest.approx(ch["transition_start_s"], abs=1e-3)
        assert ch["second_core_start_s"] + ch["second_core_seconds"] < 8.0 - 0.5
        # Each interaction's contacts lie in its own part of the clip, with the transition between.
        split_f = (ch["transition_start_s"] + 0.5 * ch["transition_s"]) * c.fps
        early = [ct for ct in m["contacts"] if ct["end"] <= split_f]
        late = [ct for ct in m["contacts"] if ct["start"] >= split_f]
        assert early and late and len(early) + len(late) == len(m["contacts"]), (name, seed, m["contacts"])
        assert min(ct["start"] for ct in late) - max(ct["end"] for ct in early) >= 0.8 * c.fps, (name, seed)
        for ct in m["contacts"]:
            assert checks.contact_distance(c.actor, c.reactor, ct)[ct["start"] : ct["end"]].max() < 0.02, (name, ct)
        # The clip starts with a walk in (the first interaction's approach) and a start gap.
        assert np.linalg.norm(c.actor[0, 0, :2] - c.reactor[0, 0, :2]) >= 0.95
        assert m["max_penetration_outside_contacts_m"] <= 0.008


def test_handshake_then_walk_hand_in_hand_turns_from_face_to_face_to_side_by_side(chained):
    for seed in SEEDS:
        c = chained[("handshake+hold_hands_walk", seed)]
        x, y = c.actor.astype(np.float64), c.reactor.astype(np.float64)
        ct = c.meta["contacts"]
        mid1 = (ct[0]["start"] + ct[0]["end"]) // 2  # the shake
        mid2 = (ct[-1]["start"] + ct[-1]["end"]) // 2  # walking hand in hand
        ya, yb = _hips_yaw(x), _hips_yaw(y)
        assert _angle(ya[mid1], yb[mid1]) > np.radians(150)  # face to face
        assert _angle(ya[mid2], yb[mid2]) < np.radians(30)  # side by side, the same way
        walked = np.linalg.norm(x[ct[-1]["end"] - 1, 0, :2] - x[ct[-1]["start"], 0, :2])
        assert walked > 0.2, walked  # and they walk off together


def test_deterministic_per_seed_and_seeds_differ():
    a, b = generate_clip("high_five+pull", 7, EIGHT), generate_clip("high_five+pull", 7, EIGHT)
    assert np.array_equal(a.actor, b.actor) and np.array_equal(a.reactor, b.reactor)
    assert a.meta["params"] == b.meta["params"] and a.meta["contacts"] == b.meta["contacts"]
    c = generate_clip("high_five+pull", 8, EIGHT)
    assert np.abs(a.actor - c.actor).mean() > 0.05


def test_longer_clips_lengthen_the_scene():
    c = generate_clip("handshake+shoulder_touch", 2, SynthConfig(seconds=10.0))
    ch = c.meta["params"]["setup"]["chain"]
    assert c.num_frames == 200 and ch["second_core_start_s"] + ch["second_core_seconds"] < 10.0 - 0.5
    assert ch["first_core_start_s"] > 1.0  # the first part has more time to walk in


def test_default_families_add_the_chains_that_fit():
    assert SynthConfig(seconds=4.0).families == FAMILIES
    assert SynthConfig(seconds=7.5).families == FAMILIES + tuple(f for f in CHAINS if min_seconds(f) <= 7.5)
    assert SynthConfig(seconds=8.0).families == FAMILIES + CHAINS
    assert all(7.5 <= min_seconds(f) <= 8.0 for f in CHAINS)
    with pytest.raises(InputError, match="real setup only"):
        generate_clip("high_five+pull", 0, SynthConfig(seconds=8.0, setup="v4"))
    with pytest.raises(InputError, match="at least"):
        generate_clip("handshake+hold_hands_walk", 0, SynthConfig(seconds=6.0))


def test_cli_names_chains_and_refuses_unknown_ones(cli, tmp_path):
    code, _, err = cli("synth", "-o", tmp_path / "d", "--clips", "1", "--seconds", "8", "--split", "test",
                       "--families", "handshake+hold_hands_walk", "--workers", "1", "-q")
    assert code == 0, err
    assert (tmp_path / "d" / "test" / "handshake+hold_hands_walk_2000000.npz").is_file()
    code, _, err = cli("synth", "-o", tmp_path / "e", "--clips", "1", "--seconds", "8", "--families", "handshake+pull")
    assert code == 2 and err.startswith("error:") and "high_five+pull" in err and "Traceback" not in err
    assert not (tmp_path / "e").exists()
