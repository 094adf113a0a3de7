"""The real-actor evaluation (issue 20): the geometry of its metrics on hand-made persons, and the bench on the
real CMU pair."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from remos_sim.errors import InputError
from remos_sim.eval.metrics import bootstrap_mean
from remos_sim.eval.real_actor import (
    RealActorBar,
    RealActorConfig,
    RigidMove,
    draw_moves,
    evaluate_direction,
    heading_error_deg,
    measure,
    meeting_frames,
    move_pair,
    pelvis_error_m,
)
from remos_sim.motion.clip import PairClip
from remos_sim.skeleton import SMPLH22, SMPLH52

TOL = 1e-9  # float64 geometry; the clip stores float32, so metrics through a PairClip hold to 1e-4


def person(root_xy, yaw_rad: float, n: int = 5) -> np.ndarray:
    """(n, 22, 3) a smplh22 stand-in: joints spread around the root, hips on the side axis, so the person
    faces `yaw_rad` (0 = +X) and stands at `root_xy` [m] (the same pose every frame)."""
    rng = np.random.default_rng(0)
    local = rng.normal(0, 0.3, (22, 3))
    local[0] = 0.0
    L, R = 1, 2  # left_hip, right_hip of smplh22
    local[L], local[R] = (0.0, 0.1, 0.0), (0.0, -0.1, 0.0)  # facing +X: left hip at +Y
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    w = local @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
    w[:, :2] += root_xy
    w[:, 2] += 0.9
    return np.repeat(w[None], n, 0)


def pair(actor_xy=(2.0, 0.0), reactor_yaw=0.0, n=5) -> PairClip:
    return PairClip(actor=person(actor_xy, math.pi, n), reactor=person((0.0, 0.0), reactor_yaw, n),
                    skeleton=SMPLH22, fps=20.0, body_only=True)


@pytest.mark.parametrize("yaw_deg", [0.0, 30.0, -50.0, 170.0])
def test_known_yaw_gives_known_heading(yaw_deg):
    """A reactor at the origin turned by yaw, the actor on +X: the heading error is |yaw| (to 1e-9 deg)."""
    r, a = person((0, 0), math.radians(yaw_deg)), person((2, 0), math.pi)
    assert heading_error_deg(r, a, SMPLH22, np.ones(5, bool)) == pytest.approx(abs(yaw_deg), abs=TOL)
    # the actor on +Y instead: the reactor facing +X is 90 degrees off, facing +Y 0
    a = person((0, 3), 0.0)
    assert heading_error_deg(person((0, 0), 0.0), a, SMPLH22, np.ones(5, bool)) == pytest.approx(90.0, abs=TOL)
    assert heading_error_deg(person((0, 0), math.pi / 2), a, SMPLH22, np.ones(5, bool)) == pytest.approx(0, abs=TOL)


def test_heading_averages_only_the_meeting_frames():
    r = np.concatenate([person((0, 0), 0.0, 3), person((0, 0), math.radians(40), 2)])
    a = person((2, 0), math.pi, 5)
    meet = np.array([False, False, False, True, True])
    assert heading_error_deg(r, a, SMPLH22, meet) == pytest.approx(40.0, abs=TOL)
    assert heading_error_deg(r, a, SMPLH22, ~meet) == pytest.approx(0.0, abs=TOL)


def test_pelvis_error_is_the_root_distance_over_the_meeting():
    real = person((0, 0), 0.0, 4)
    pred = real.copy()
    pred[2:] += (0.3, 0.4, 0.0)  # 0.5 m off on frames 2, 3
    assert pelvis_error_m(pred, real, np.array([0, 0, 1, 1], bool)) == pytest.approx(0.5, abs=TOL)
    assert pelvis_error_m(pred, real, np.array([1, 1, 1, 1], bool)) == pytest.approx(0.25, abs=TOL)


def test_meeting_frames_are_within_the_margin_of_the_minimum_gap():
    gaps = np.array([2.0, 1.0, 0.75, 0.7, 0.79, 0.81, 1.5])
    a = np.zeros((7, 22, 3))
    r = np.zeros((7, 22, 3))
    r[:, 0, 0] = gaps
    r[:, 0, 2] = 5.0  # height is left out: the gap is horizontal
    assert meeting_frames(a, r, margin_m=0.1).tolist() == [False, False, True, True, True, False, False]
    assert meeting_frames(a, r, margin_m=0.0).tolist() == [False, False, False, True, False, False, False]


def test_rigid_move_is_rigid_seeded_and_within_its_ranges():
    cfg = RealActorConfig(samples=20, seed=3, max_shift_m=1.5)
    moves = draw_moves(cfg)
    assert moves == draw_moves(cfg) and moves != draw_moves(RealActorConfig(samples=20, seed=4))
    assert all(-math.pi <= m.yaw_rad < math.pi and max(map(abs, m.shift_xy_m)) <= 1.5 for m in moves)
    x = np.random.default_rng(1).normal(size=(6, 22, 3))
    y = moves[0].apply(x)
    d = lambda p: np.linalg.norm(p.reshape(-1, 3)[:, None] - p.reshape(-1, 3)[None], axis=-1)  # noqa: E731
    np.testing.assert_allclose(d(y), d(x), atol=TOL)
    np.testing.assert_allclose(y[..., 2], x[..., 2], atol=0)  # a floor move: heights unchanged
    quarter = RigidMove(yaw_rad=math.pi / 2, shift_xy_m=(1.0, 2.0)).apply(np.array([1.0, 0.0, 0.5]))
    np.testing.assert_allclose(quarter, [1.0, 3.0, 0.5], atol=TOL)  # turned about the origin, then shifted


def test_the_real_reactor_scores_zero_and_its_reference_under_any_move():
    """Measured against itself, the real reactor has MPJPE 0, pelvis error 0 and its own heading; a rigid move
    of the pair changes none of the three (to 1e-4: the clip holds float32)."""
    clip = pair(reactor_yaw=math.radians(25))
    base = measure(clip.reactor, clip)
    assert base.mpjpe_mm == 0 and base.pelvis_m == 0
    assert base.heading_deg == pytest.approx(25.0, abs=1e-4) and base.heading_real_deg == base.heading_deg
    for move in draw_moves(RealActorConfig(samples=4, seed=7)):
        moved = move_pair(clip, move)
        m = measure(moved.reactor, moved)
        assert m.mpjpe_mm < 1e-4 and m.pelvis_m < 1e-7
        assert m.heading_deg == pytest.approx(25.0, abs=1e-4) and m.heading_real_deg == pytest.approx(25, abs=1e-4)


def test_measure_reads_the_body_joints_of_a_hand_sample():
    """A 52-joint sample (fingers after the body) is measured on its 22 body joints; a 0.1 m shift of the whole
    body gives MPJPE 100 mm and pelvis error 0.1 m."""
    clip = pair()
    pred = np.zeros((5, SMPLH52.num_joints, 3))
    pred[:, SMPLH52.body_indices] = clip.reactor + (0.0, 0.1, 0.0)
    pred[:, SMPLH52.hand_indices] = 50.0  # fingers far off: not counted
    m = measure(pred, clip)
    assert m.mpjpe_mm == pytest.approx(100.0, abs=1e-3) and m.pelvis_m == pytest.approx(0.1, abs=1e-6)


def test_evaluate_direction_moves_the_pair_and_swaps_the_roles():
    """Direction B samples the clip's actor; each call sees the pair moved by move i with seed + i; a sampler
    returning the real reactor scores zero."""
    clip = pair(reactor_yaw=math.radians(10))
    cfg = RealActorConfig(samples=2, seed=5)
    seen = []

    def oracle(moved, seed):
        seen.append((moved, seed))
        return moved.reactor

    rows = evaluate_direction(clip, "B", oracle, cfg)
    assert [s for _, s in seen] == [5, 6] and all(r.mpjpe_mm < 1e-4 for r in rows)
    m0 = draw_moves(cfg)[0]
    np.testing.assert_allclose(seen[0][0].reactor, m0.apply(clip.actor), atol=1e-5)  # B: the actor is sampled
    with pytest.raises(InputError):
        evaluate_direction(clip, "C", oracle, cfg)


def test_bar_and_bootstrap():
    bar = RealActorBar()
    assert bar.check({"mpjpe_mm": 400.0, "pelvis_m": 0.3, "heading_deg": float("nan")}) == {
        "mpjpe_mm": True, "pelvis_m": False, "heading_deg": False}
    mean, lo, hi = bootstrap_mean(np.array([1.0, 2.0, 3.0, np.nan]))
    assert mean == 2.0 and 1.0 <= lo < 2.0 < hi <= 3.0
    assert bootstrap_mean(np.array([4.0])) == (4.0, 4.0, 4.0)
    assert all(math.isnan(v) for v in bootstrap_mean(np.array([np.nan])))


def test_config_refuses_bad_values():
    for bad in ({"samples": 0}, {"max_shift_m": -1}, {"margin_m": float("nan")}, {"directions": ("A", "X")},
                {"directions": ()}):
        with pytest.raises(InputError):
            RealActorConfig(**bad)


def _bench(*args, cwd=REPO):
    return subprocess.run([sys.executable, str(REPO / "bench" / "bench_real_actor.py"), *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_bench_on_the_cmu_pair(cmu_pair, tmp_path, cli):
    """One sample, one direction, no guidance, 3 DDIM steps with the shipped model: complete, finite output;
    ``remos-sim eval --real-actor`` on the two BVH files gives the same numbers (the same moves and seeds; to 1e-3
    mm and deg, as float rounding differs between thread counts)."""
    out = tmp_path / "ra"
    r = _bench("--samples", "1", "--directions", "A", "--guidance", "none", "--steps", "3",
               "--cmu-dir", str(cmu_pair[0].parent), "--out", str(out), "-q")
    assert r.returncode == 0, r.stderr
    res = json.loads((tmp_path / "ra.json").read_text())
    (name, ck), = res["results"].items()
    label = "`models/remos-synth`, guidance `none`, placement `predicted`"  # placement guidance: the default
    assert name == label and ck["checkpoint"] == "models/remos-synth"
    assert ck["guidance"] == "none" and ck["placement"] == "predicted"
    assert list(ck["directions"]) == ["A"] and len(res["moves"]) == 1
    for s in (ck["directions"]["A"]["summary"], ck["pooled"]):
        for k in ("mpjpe_mm", "pelvis_m", "heading_deg", "heading_real_deg"):
            assert s[k]["n"] == 1 and all(math.isfinite(s[k][q]) for q in ("mean", "low", "high")), (k, s[k])
    assert 0 < ck["pooled"]["mpjpe_mm"]["mean"] < 5000 and 0 <= ck["pooled"]["heading_deg"]["mean"] <= 180
    assert set(ck["passes"]) == {"mpjpe_mm", "pelvis_m", "heading_deg"}
    md = (tmp_path / "ra.md").read_text()
    assert label in md and "| pooled | 1 |" in md and "FAIL" in md + "PASS"
    # the same command again refuses to overwrite, in one error line and exit code 2
    r = _bench("--samples", "1", "--directions", "A", "--guidance", "none", "--steps", "3",
               "--cmu-dir", str(cmu_pair[0].parent), "--out", str(out), "-q")
    assert r.returncode == 2 and r.stderr.startswith("error:") and len(r.stderr.strip().splitlines()) == 1

    code, stdout, err = cli("eval", "--real-actor", *cmu_pair, "--samples", "1", "--guidance", "none", "--steps", "3",
                            "-o", tmp_path / "cli.json", "-q")
    assert code == 0, err
    got = json.loads((tmp_path / "cli.json").read_text())["results"]["guidance none"]
    assert list(got["directions"]) == ["A", "B"] and "| pooled | 2 |" in stdout
    for k, v in ck["directions"]["A"]["per_sample"][0].items():
        # 1e-3 of the unit (1 um, 1e-3 deg): the bench's own process may run another number of torch threads
        assert got["directions"]["A"]["per_sample"][0][k] == pytest.approx(v, abs=1e-3), k


def test_eval_real_actor_bad_input(cli, tmp_path):
    for argv, words in ((["x.bvh"], "two BVH files"), (["a.bvh", "b.bvh", "c.bvh"], "two BVH files"),
                        (["a.npz", "--data", str(tmp_path)], "leave out --data"),
                        (["a.npz", "--physics"], "leave out --physics")):
        code, out, err = cli("eval", "--real-actor", *argv)
        assert code == 2 and err.startswith("error:") and words in err and len(err.strip().splitlines()) == 1, err


def test_bench_bad_input_is_one_error_line(tmp_path):
    r = _bench("--cmu-dir", str(tmp_path), "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and r.stderr.startswith("error:") and "18_01.bvh" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not list(tmp_path.iterdir())
    r = _bench("--checkpoint", str(tmp_path / "nope"), "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "no such folder" in r.stderr
    r = _bench("--checkpoint", "models/remos-synth", "--checkpoint", "models/remos-synth", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "twice" in r.stderr
    r = _bench("--samples", "0", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and r.stderr.startswith("error:") and not list(tmp_path.iterdir())
    r = _bench("--retrieval", str(tmp_path / "nope"), "--cmu-dir", str(tmp_path), "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "--retrieval" in r.stderr and "no such folder" in r.stderr
    for bad in ("x", "-1"):
        r = _bench("--keyframes", bad, "--cmu-dir", str(tmp_path), "--out", str(tmp_path / "x"))
        assert r.returncode == 2 and r.stderr.startswith("error: --keyframes") and not list(tmp_path.iterdir())


@pytest.mark.parametrize("placement", ["none", "predicted"])
def test_shipped_reaction_moves_with_the_pair(cmu_pair, placement):
    """Issue 20: a rigid move of the input pair moves the sampled reactor by the same move (to 1e-4 m, same
    seed); the shipped model (actor-facing window frames) holds it on the real pair, with and without the
    placement guidance (its plan moves with the actor), so its real-actor figures vary with the sampling seed,
    not with the move."""
    from remos_sim.eval.evaluate import EvalConfig
    from remos_sim.eval.real_actor import model_sampler
    from remos_sim.motion.convert import ConvertConfig, convert_bvh
    from remos_sim.nn.checkpoint import SHIPPED_CHECKPOINT, load_model

    clip = convert_bvh(*cmu_pair, config=ConvertConfig(fps=20.0))
    model, _ = load_model(SHIPPED_CHECKPOINT)
    sample = model_sampler(model, EvalConfig(samples=1, steps=3, guidance="spatial", placement=placement,
                                             baselines=False))
    base = sample(clip, 0)
    for move in draw_moves(RealActorConfig(samples=2, seed=1)):
        np.testing.assert_allclose(sample(move_pair(clip, move), 0), move.apply(base), atol=1e-4)


def test_keyframe_sampler_starts_where_the_real_reactor_starts(cmu_pair):
    """``model_sampler(..., keyframes=(0,))`` (bench_real_actor --keyframes): the sampled reactor's first frame
    is the real reactor's (in-betweening returns known joints exactly), the rest is sampled (it differs)."""
    from remos_sim.eval.evaluate import EvalConfig
    from remos_sim.eval.real_actor import model_sampler
    from remos_sim.motion.convert import ConvertConfig, convert_bvh
    from remos_sim.nn.checkpoint import SHIPPED_CHECKPOINT, load_model

    clip = convert_bvh(*cmu_pair, config=ConvertConfig(fps=20.0))
    model, _ = load_model(SHIPPED_CHECKPOINT)
    cfg = EvalConfig(samples=1, steps=3, guidance="none", baselines=False)
    given = model_sampler(model, cfg, keyframes=(0,))(clip, 0)[:, :22]
    free = model_sampler(model, cfg)(clip, 0)[:, :22]
    np.testing.assert_allclose(given[0], clip.reactor[0], atol=1e-5)
    assert np.linalg.norm(free[0] - clip.reactor[0], axis=-1).mean() > 0.05  # unconstrained, it starts elsewhere
    assert np.linalg.norm(given[1:] - clip.reactor[1:], axis=-1).mean() > 1e-3  # the other frames are sampled
