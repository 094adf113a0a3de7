"""Tracking speed on the real CMU pair: real-time factor of tracking vs bare mj_step of the same scene,
and the speed-up of a batch of 16 clips on 2 threads.

    python bench/bench_track.py [--pair PAIR.npz]   (default: converts ../shared/data/cmu_pairs at 20 fps)
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from remos_sim.motion.clip import load_pair
from remos_sim.physics.tracker import GRAVITY, TrackConfig, track, track_batch

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu_pairs"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--pair", help="pair file (default: the CMU pair, converted at 20 fps)")
    ap.add_argument("--batch", type=int, default=16)
    args = ap.parse_args()
    if args.pair is None:
        from remos_sim.cli import main as cli

        args.pair = str(Path(tempfile.mkdtemp()) / "cmu_pair.npz")
        cli(["convert", str(SHARED / "18_01.bvh"), str(SHARED / "19_01.bvh"), "-o", args.pair, "--quiet"])
    clip = load_pair(args.pair)
    cfg = TrackConfig()
    track(clip, cfg)  # warm up
    t0 = time.perf_counter()
    r = track(clip, cfg)
    total = time.perf_counter() - t0
    # bare mj_step of the same scene, same number of steps, from the same start state
    m = mujoco.MjModel.from_xml_string(r.scene_xml)
    d = mujoco.MjData(m)
    d.qpos[:] = np.concatenate(list(r.target_qpos[:, 0]))
    nsteps = round(r.sim_seconds / m.opt.timestep)
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, nstep=nsteps)
    bare = time.perf_counter() - t0
    print(f"clip: {clip.num_frames} frames at {clip.fps:g} fps ({r.sim_seconds:.2f} s), "
          f"timestep {m.opt.timestep:.5f} s")
    print(f"{'':28s}{'wall [s]':>10s}{'x real time':>14s}")
    print(f"{'bare mj_step':28s}{bare:10.3f}{r.sim_seconds / bare:14.1f}")
    print(f"{'tracking loop':28s}{r.wall_seconds:10.3f}{r.sim_seconds / r.wall_seconds:14.1f}")
    print(f"{'track() incl. retarget':28s}{total:10.3f}{r.sim_seconds / total:14.1f}")
    print(f"tracking loop cost / bare mj_step: {r.wall_seconds / bare:.2f}")
    for i, who in enumerate(("actor", "reactor")[: r.num_persons]):
        F = np.linalg.norm(r.residual_wrench[i, 1:, :3], axis=-1)
        print(f"{who}: tracking error {r.tracking_error_mm[i].mean():.1f} mm (max {r.tracking_error_mm[i].max():.1f}), "
              f"residual force {F.mean():.1f} N = {100 * F.mean() / (r.mass[i] * GRAVITY):.1f} % of body weight, "
              f"frames within 0.5 m {100 * (r.tracking_error_mm[i] < 500).mean():.0f} %")
    clips = [clip] * args.batch
    t0 = time.perf_counter()
    track_batch(clips, cfg, threads=1)
    one = time.perf_counter() - t0
    t0 = time.perf_counter()
    track_batch(clips, cfg, threads=2)
    two = time.perf_counter() - t0
    print(f"batch of {args.batch}: 1 thread {one:.2f} s, 2 threads {two:.2f} s, speed-up {one / two:.2f}")


if __name__ == "__main__":
    main()
