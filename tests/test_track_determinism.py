"""`track` is deterministic, and the synthetic clips that used to blow up stay stable.

Determinism: the same clip and config give bit-identical ``qpos`` in fresh processes that import the
heavy libraries in different orders (torch/scipy/warp first, or the tracker first, with different
OpenBLAS thread settings), in this process, and on a forked ``track_batch`` worker. The tracker runs
with one BLAS thread (:mod:`remos_sim.physics.blas`), starts every run from a fresh ``MjData``, and
keeps no state between calls, so there is no legitimate source of difference: the test asks for
equality, bit for bit.

Robustness: synthetic dance 0/1 and spar 0 went unstable (NaN or exploding velocities) or fell in
earlier versions. The causes were a 2 pi jump of the root yaw target after a retargeting restart,
unbounded feed-forward torques for infeasible targets, unbounded root feedback far from the target
and the root's Euler-chain singularity of a fallen humanoid (notes physics4).
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("mujoco")
synth = pytest.importorskip("remos_sim.synth")

from remos_sim.physics.tracker import TrackConfig, track, track_batch  # noqa: E402

FAMILY, SEED = "dance", 0

_SCRIPT = textwrap.dedent("""
    import sys
    for name in sys.argv[2].split(","):
        if name:
            try:
                __import__(name)
            except ImportError:
                pass
    import numpy as np
    from remos_sim.physics.tracker import TrackConfig, track
    from remos_sim.synth import generate_clip
    r = track(generate_clip({family!r}, {seed}), TrackConfig())
    np.savez(sys.argv[1], qpos=r.qpos, target=r.target_qpos, unstable=r.unstable_frame)
""").format(family=FAMILY, seed=SEED)


def _fresh_process(out, first_imports: str, blas_threads: str | None):
    env = dict(os.environ)
    env.pop("OPENBLAS_NUM_THREADS", None)
    if blas_threads is not None:
        env["OPENBLAS_NUM_THREADS"] = blas_threads
    subprocess.run([sys.executable, "-c", _SCRIPT, str(out), first_imports], check=True, env=env,
                   capture_output=True, timeout=300)
    with np.load(out) as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def here():
    clip = synth.generate_clip(FAMILY, SEED)
    return clip, track(clip, TrackConfig())


@pytest.mark.slow
def test_track_is_bit_identical_across_processes_and_import_orders(here, tmp_path):
    _, r = here
    a = _fresh_process(tmp_path / "a.npz", "", None)  # the tracker first, default BLAS threads
    b = _fresh_process(tmp_path / "b.npz", "torch,scipy.linalg,scipy.optimize,warp", "2")
    for other in (a, b):
        assert np.array_equal(other["target"], r.target_qpos)
        assert np.array_equal(other["qpos"], r.qpos)
        assert int(other["unstable"]) == r.unstable_frame


def test_forked_batch_runs_are_bit_identical(here):
    clip, r = here  # the forked workers copy a process that has tracked before: no state carries over
    forked = track_batch([clip, clip], TrackConfig(), threads=2)
    for f in forked:
        assert np.array_equal(f.qpos, r.qpos)
        assert np.array_equal(f.residual_wrench, r.residual_wrench)


@pytest.mark.parametrize(("family", "seed"), [("dance", 0), ("dance", 1), ("spar", 0)])
def test_formerly_unstable_synthetic_clips_stay_stable(family, seed, here):
    clip, r = here if (family, seed) == (FAMILY, SEED) else (None, None)
    if r is None:
        clip = synth.generate_clip(family, seed)
        r = track(clip, TrackConfig())
    assert r.unstable_frame == -1, (family, seed, r.unstable_frame)
    assert np.isfinite(r.qpos).all() and np.isfinite(r.residual_wrench).all()
    # the actor is always upright; so is the reactor, except in dance 0's underarm turn, where the input
    # spins the hips about 200 degrees over a planted foot (beyond the legs' joint ranges): there a fall
    # is the honest outcome, reported in fall_frame, and the run stays stable
    assert r.fall_frame[0] == -1, (family, seed, r.fall_frame)
    if (family, seed) != ("dance", 0):
        assert r.fall_frame[1] == -1, (family, seed, r.fall_frame)
