"""bench/bench_placement.py: the frame-0 placement probe is in the actor's own frame, and its bad input."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from conftest import REPO

sys.path.insert(0, str(REPO / "bench"))

import bench_placement as bp  # noqa: E402

from remos_sim.eval.real_actor import RigidMove, move_pair  # noqa: E402
from remos_sim.motion.normalize import facing_yaw  # noqa: E402
from remos_sim.synth import generate_clip  # noqa: E402


def test_probe_sees_the_pair_in_the_actors_frame():
    """A rigid move of the pair (a yaw and a floor shift) leaves the probe's features and target unchanged
    (to 1e-6 m: move_pair stores float32); the target is the reactor's frame-0 root ahead of the actor and to its left,
    as the project's facing_yaw gives its heading."""
    clip = generate_clip("handshake", 3)
    moved = move_pair(clip, RigidMove(yaw_rad=2.1, shift_xy_m=(1.5, -0.7)))
    np.testing.assert_allclose(bp.probe_features(moved, 40), bp.probe_features(clip, 40), atol=1e-6)
    np.testing.assert_allclose(bp.probe_target(moved), bp.probe_target(clip), atol=1e-6)
    # Against the project's own facing (motion.normalize.facing_yaw: the hip line's normal, +X ahead, +Y left).
    yaw = float(facing_yaw(clip.actor[:1, None].astype(np.float64), clip.skeleton)[0])
    d = (clip.reactor[0, 0, :2] - clip.actor[0, 0, :2]).astype(np.float64)
    ahead = d @ [np.cos(yaw), np.sin(yaw)]
    left = d @ [-np.sin(yaw), np.cos(yaw)]
    np.testing.assert_allclose(bp.probe_target(clip), [ahead, left], atol=1e-9)


def test_bench_bad_input_is_one_error_line(tmp_path):
    for args, words in ((["--data", str(tmp_path / "nope")], "nope"),
                        (["--data", str(tmp_path), "--checkpoint", str(tmp_path / "no")], "no such folder")):
        r = subprocess.run([sys.executable, str(REPO / "bench" / "bench_placement.py"), *args,
                            "--out", str(tmp_path / "x")], cwd=REPO, capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and r.stderr.startswith("error:") and words in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and not list(tmp_path.glob("x.*"))
