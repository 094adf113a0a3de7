"""bench/bench_real_contact.py: whether the hands meet in MuJoCo, and its bad input."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

pytest.importorskip("mujoco")
sys.path.insert(0, str(REPO / "bench"))

import bench_real_contact as brc  # noqa: E402

from remos_sim.physics.fidelity import clip_planned_contacts  # noqa: E402
from remos_sim.sampling import touch_plan  # noqa: E402
from remos_sim.synth import generate_clip  # noqa: E402


def test_hands_meet_where_the_reference_shakes_them_and_not_a_step_away():
    """A synthetic right-hand handshake, its reference reactor tracked onto its planned contacts: the right hands
    are in MuJoCo contact over most of the planned frames with a kinematic gap of at most 5 mm; the reactor
    moved 0.5 m back along the line between the two: no contact and a gap of more than 0.25 m."""
    clip = generate_clip("handshake", 3)
    (c, *_) = clip_planned_contacts(clip)
    assert c.hand.endswith("right_hand") and c.other.endswith("right_hand")
    meet = np.zeros(clip.num_frames, bool)
    meet[c.start:c.end] = True
    plan = touch_plan(clip, "planned")
    m = brc.measure(clip, plan, meet)
    assert m["meet_touch"] >= 0.8 and m["meet_near"] >= m["meet_touch"] and m["kin_gap_mm"] <= 5.0, m
    assert m["plan_right"] == 1.0 and m["fell"] == 0
    away = clip.reactor[:, 0, :2] - clip.actor[:, 0, :2]
    away = np.concatenate([away / np.linalg.norm(away, axis=-1, keepdims=True), np.zeros((len(away), 1))], -1)
    far = brc.measure(clip.replace(reactor=clip.reactor + 0.5 * away[:, None]), plan, meet)
    assert far["meet_touch"] == 0.0 and far["meet_near"] == 0.0 and far["kin_gap_mm"] > 250.0, far


def _bench(*args):
    return subprocess.run([sys.executable, str(REPO / "bench" / "bench_real_contact.py"), *args], cwd=REPO,
                          capture_output=True, text=True, timeout=300)


def test_bench_bad_input_is_one_error_line(tmp_path):
    for args, words in ((["--cmu-dir", str(tmp_path)], "18_01.bvh"), (["--samples", "0"], "--samples"),
                        (["--checkpoint", str(tmp_path / "nope")], "no such folder")):
        r = _bench(*args, "--out", str(tmp_path / "x"))
        assert r.returncode == 2 and r.stderr.startswith("error:") and words in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and not list(tmp_path.iterdir())
