"""Nearest-neighbour reactors (remos_sim.eval.retrieval): a training window finds itself, retrieval moves with
the actor, the family filter, and clear errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from remos_sim.errors import InputError
from remos_sim.eval.real_actor import RigidMove
from remos_sim.eval.retrieval import MotionBank, canonical_frame
from remos_sim.motion.clip import PairClip
from remos_sim.skeleton import SMPLH22, SMPLH52

TOL_M = 1e-4  # float32 banks of float32 clips, turned and shifted by metres


def walker(rng, n: int, start_xy, yaw: float) -> np.ndarray:
    """(n, 22, 3) a smplh22 stand-in walking along `yaw` from `start_xy` at 1 m/s (20 fps), the hips on its
    side axis (left hip at +Y of its facing), a random pose that sways a little every frame."""
    local = rng.normal(0, 0.3, (22, 3))
    local[0] = 0.0
    local[1], local[2] = (0.0, 0.1, 0.0), (0.0, -0.1, 0.0)  # left_hip, right_hip: facing +X
    c, s = math.cos(yaw), math.sin(yaw)
    turn = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
    t = np.arange(n)[:, None, None] / 20.0
    sway = 0.02 * np.sin(7 * t + rng.uniform(0, 6, (1, 22, 3)))
    sway[:, :3] = 0.0
    w = (local[None] + sway) @ turn
    w[..., :2] += np.asarray(start_xy) + t * np.array([c, s])
    w[..., 2] += 0.9
    return w


def clips(count: int = 6, n: int = 30, seed: int = 0) -> list[PairClip]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        yaw = rng.uniform(-math.pi, math.pi)
        start = rng.uniform(-3, 3, 2)
        a = walker(rng, n, start, yaw)
        r = walker(rng, n, start + rng.uniform(1, 2) * np.array([math.cos(yaw), math.sin(yaw)]), yaw + math.pi)
        out.append(PairClip(actor=a, reactor=r, skeleton=SMPLH22, fps=20.0, body_only=True,
                            meta={"family": "handshake" if i % 2 else "push"}))
    return out


def test_a_training_window_finds_itself_and_its_own_reactor():
    train = clips()
    bank = MotionBank.from_clips(train, SMPLH22, 20, stride=5)
    assert len(bank.actor_c) == 6 * 3 * 2  # windows at 0, 5, 10 of 30 frames, both roles
    c = train[3]
    for start in (0, 10):
        actor, reactor = c.actor[start: start + 20], c.reactor[start: start + 20]
        idx = bank.nearest(actor, 4)
        assert bank.distances(actor)[idx[0]] < TOL_M and np.all(np.diff(bank.distances(actor)[idx]) >= 0)
        np.testing.assert_allclose(bank.reactor(actor, idx[0]), reactor, atol=TOL_M)
        # the roles swapped: the reactor as actor retrieves the actor
        np.testing.assert_allclose(bank.reactor(reactor, bank.nearest(reactor, 1)), actor, atol=TOL_M)


def test_retrieval_moves_with_the_actor():
    """A rigid move of the actor (a yaw about +Z and a floor shift) picks the same neighbours and moves their
    reactors (and their mean) by the same move."""
    train = clips()
    bank = MotionBank.from_clips(train, SMPLH22, 20)
    query = clips(1, seed=5)[0].actor[:20]
    idx = bank.nearest(query, 5)
    for move in (RigidMove(yaw_rad=2.1, shift_xy_m=(1.5, -0.7)), RigidMove(yaw_rad=-0.4, shift_xy_m=(0.0, 3.0))):
        moved = move.apply(query)
        np.testing.assert_array_equal(bank.nearest(moved, 5), idx)
        np.testing.assert_allclose(bank.distances(moved), bank.distances(query), atol=TOL_M)
        for pick in (idx[0], idx):
            np.testing.assert_allclose(bank.reactor(moved, pick), move.apply(bank.reactor(query, pick)), atol=TOL_M)


def test_mean_of_neighbours_is_the_mean_of_their_reactors():
    bank = MotionBank.from_clips(clips(), SMPLH22, 20)
    query = clips(1, seed=5)[0].actor[:20]
    idx = bank.nearest(query, 3)
    each = np.stack([bank.reactor(query, i) for i in idx])
    np.testing.assert_allclose(bank.reactor(query, idx), each.mean(0), atol=TOL_M)


def test_canonical_frame_of_a_known_actor():
    a = walker(np.random.default_rng(1), 4, (2.0, -1.0), math.radians(60))
    origin, yaw = canonical_frame(a, SMPLH22)
    np.testing.assert_allclose(origin, [2.0, -1.0, 0.0], atol=1e-9)
    assert math.degrees(float(yaw)) == pytest.approx(60.0, abs=1e-6)


def test_family_filter_and_errors():
    train = clips()
    bank = MotionBank.from_clips(train, SMPLH22, 20)
    query = train[0].actor[:20]
    assert set(bank.families[bank.nearest(query, 50, family="handshake")]) == {"handshake"}
    assert len(bank.nearest(query, 50, family="handshake")) == 3 * 3 * 2  # k clipped to what the family has
    with pytest.raises(InputError, match="no window of the family 'dance'"):
        bank.nearest(query, 3, family="dance")
    with pytest.raises(InputError, match="frames x joints"):
        bank.nearest(train[0].actor[:19], 3)
    with pytest.raises(InputError, match="40 frames long or longer"):
        MotionBank.from_clips(train, SMPLH22, 40)
    with pytest.raises(InputError, match="has no joint"):
        MotionBank.from_clips(train, SMPLH52, 20)  # smplh22 clips lack the finger joints


def test_bench_bad_input_is_one_error_line(tmp_path):
    import subprocess
    import sys

    from conftest import REPO

    def bench(*argv):
        return subprocess.run([sys.executable, str(REPO / "bench" / "bench_retrieval.py"), *argv], cwd=REPO,
                              capture_output=True, text=True, timeout=120)

    for argv, words in ((["--data", str(tmp_path / "nope")], "no such folder"),
                        (["--data", str(tmp_path), "--samples", "30"], "--samples must be in [1, --k]")):
        r = bench(*argv, "--out", str(tmp_path / "x"))
        assert r.returncode == 2 and r.stderr.startswith("error:") and words in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and not list(tmp_path.iterdir())
