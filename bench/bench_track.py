"""Tracking speed on the real CMU pair: real-time factor of tracking vs bare mj_step of the same scene,
and the speed-up of a batch of 16 clips on 2 worker processes vs 1, side by side on the same clips.

    python bench/bench_track.py [--pair PAIR.npz] [--batch 16] [--repeats 3] [--loop-repeats 5]
    (default pair: converts ../shared/data/cmu_pairs at 20 fps)

The machine's load average is printed before and after: on shared cores the batch speed-up is bounded
by the CPU the other processes leave. CPU seconds are printed too (this process for serial, the workers
for parallel): equal CPU totals mean the parallel path adds no work, so its wall-time speed-up on idle
cores is about the worker count. Beside each batch the same two processes run pure CPU work (a Python
loop): that ratio is the most any work gets from this machine's two cores, the ceiling to read the
tracking speed-up against.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from remos_sim.motion.clip import load_pair
from remos_sim.physics.tracker import GRAVITY, TrackConfig, track, track_batch

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu_pairs"


def _spin(n: int) -> int:
    """Pure CPU work (Python integer arithmetic), for the machine's own 2-process ceiling."""
    s = 0
    for i in range(n):
        s += i * i % 7
    return s


def process_ceiling(jobs: int, n: int = 400_000) -> float:
    """Wall-time speed-up of `jobs` equal pure-CPU jobs on 2 forked processes against 1: what this machine's
    two cores give any work at all (below 2 where the cores are shared, hyper-threads or throttled)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    t0 = time.perf_counter()
    for _ in range(jobs):
        _spin(n)
    one = time.perf_counter() - t0
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=2, mp_context=ctx) as ex:
        list(ex.map(_spin, [n] * jobs))
    return one / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--pair", help="pair file (default: the CMU pair, converted at 20 fps)")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=3, help="serial/parallel batch pairs to run")
    ap.add_argument("--loop-repeats", type=int, default=5, help="tracking runs; the fastest loop is reported")
    args = ap.parse_args()
    if args.pair is None:
        from remos_sim.cli import main as cli

        args.pair = str(Path(tempfile.mkdtemp()) / "cmu_pair.npz")
        cli(["convert", str(SHARED / "18_01.bvh"), str(SHARED / "19_01.bvh"), "-o", args.pair, "--quiet"])
    clip = load_pair(args.pair)
    cfg = TrackConfig()
    track(clip, cfg)  # warm up
    runs = []
    for _ in range(max(1, args.loop_repeats)):  # best of N: the machine is shared
        t0 = time.perf_counter()
        r = track(clip, cfg)
        runs.append((r.wall_seconds, time.perf_counter() - t0, r))
    _, total, r = min(runs, key=lambda x: x[0])
    total = min(x[1] for x in runs)
    # bare mj_step of the same scene, same number of steps, from the same start state
    m = mujoco.MjModel.from_xml_string(r.scene_xml)
    d = mujoco.MjData(m)
    nsteps = round(r.sim_seconds / m.opt.timestep)
    bare = np.inf
    for _ in range(max(1, args.loop_repeats)):
        mujoco.mj_resetData(m, d)
        d.qpos[:] = np.concatenate(list(r.target_qpos[:, 0]))
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, nstep=nsteps)
        bare = min(bare, time.perf_counter() - t0)
    print(f"best of {len(runs)} runs; tracking loop RTF of each run: "
          + ", ".join(f"{r.sim_seconds / w:.1f}" for w, _, _ in runs))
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
    print(f"load average before the batch: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    ratios, ceilings = [], []
    for rep in range(args.repeats):
        c0 = time.process_time()
        t0 = time.perf_counter()
        track_batch(clips, cfg, threads=1)
        one, cpu_one = time.perf_counter() - t0, time.process_time() - c0
        ch0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        track_batch(clips, cfg, threads=2)
        two = time.perf_counter() - t0
        ch1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu_two = (ch1.ru_utime + ch1.ru_stime) - (ch0.ru_utime + ch0.ru_stime)
        ratios.append(one / two)
        ceilings.append(process_ceiling(args.batch))
        print(f"batch of {args.batch} [{rep + 1}/{args.repeats}]: 1 process {one:.2f} s (CPU {cpu_one:.2f} s), "
              f"2 processes {two:.2f} s (worker CPU {cpu_two:.2f} s), speed-up {one / two:.2f}; "
              f"the same 2 processes on pure CPU work: {ceilings[-1]:.2f}")
    print(f"batch speed-up, median of {args.repeats}: {float(np.median(ratios)):.2f}; the machine's ceiling "
          f"(pure CPU work, 2 processes vs 1, a short and noisy reference): {float(np.median(ceilings)):.2f} "
          f"(load average after: {os.getloadavg()[0]:.2f})")


if __name__ == "__main__":
    main()
