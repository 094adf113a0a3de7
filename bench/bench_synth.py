"""Benchmark of the synthetic generator: N clips of T seconds, all families in turn, written to disk.

Prints the wall time of the whole data set (generation and atomic compressed writes), the clips per
second, and the ratio against the target (1,000 clips of 4 s in under 120 s on a 2-core machine),
for 1 and for 2 worker processes side by side. Also prints the acceptance measures over the clips,
the feasibility ones included (peak pelvis accelerations over 3-frame windows [g], the largest hip
turn against a planted foot [deg]).

    python bench/bench_synth.py                 # 1000 clips, 4 s, workers 2 (the target), real setup
    python bench/bench_synth.py --clips 200 --workers 1 2
    python bench/bench_synth.py --clips 200 --seconds 8 --workers 1 --setup real   # the long scenes' rate
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from remos_sim.motion.clip import load_pair
from remos_sim.skeleton import SMPLH52
from remos_sim.synth import SynthConfig, checks, generate_dataset

TARGET_S_PER_1000 = 120.0


def measure(paths: list[Path]) -> dict:
    bone = slide = pen = 0.0
    cin = horiz = down = up = twist = 0.0
    for p in paths:
        c = load_pair(p)
        for x in (c.actor, c.reactor):
            bl = SMPLH52.bone_lengths(x.astype(np.float64))
            bone = max(bone, float(np.abs(bl - bl[0]).max()))
            slide = max(slide, float(checks.foot_sliding(x).max()))
            h, v = checks.pelvis_acceleration(x, c.fps)
            horiz, down, up = (
                max(horiz, h.max() / checks.G),
                max(down, -v.min() / checks.G),
                max(up, v.max() / checks.G),
            )
            twist = max(twist, float(np.degrees(checks.planted_twist(x))))
        pen = max(pen, float(checks.penetration_outside_contacts(c.actor, c.reactor, c.meta["contacts"]).max()))
        for ct in c.meta["contacts"]:
            d = checks.contact_distance(c.actor, c.reactor, ct)
            cin = max(cin, float(d[ct["start"] : ct["end"]].max()))
    return {
        "bone_drift_m": bone,
        "foot_slide_m_per_frame": slide,
        "penetration_m": pen,
        "contact_gap_m": cin,
        "pelvis_horizontal_g": float(horiz),
        "pelvis_down_g": float(down),
        "pelvis_up_g": float(up),
        "planted_twist_deg": twist,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", type=int, default=1000)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--workers", type=int, nargs="+", default=[2])
    ap.add_argument("--measure", type=int, default=70, help="clips to run the acceptance measures on")
    ap.add_argument("--setup", default="real", choices=("real", "v4"), help="the generator's setup (default real)")
    args = ap.parse_args()
    print(f"cpus: {os.cpu_count()}  load average: {os.getloadavg()}")
    rows = []
    for w in args.workers:
        with tempfile.TemporaryDirectory() as d:
            t0, c0 = time.perf_counter(), os.times()
            cfg = SynthConfig(seconds=args.seconds, setup=args.setup)
            index = generate_dataset(d, args.clips, config=cfg, workers=w)
            dt, c1 = time.perf_counter() - t0, os.times()
            cpu = sum(getattr(c1, k) - getattr(c0, k) for k in ("user", "system", "children_user", "children_system"))
            paths = [Path(d) / sp / f for sp, fs in index["files"].items() for f in fs][: args.measure]
            m = measure(paths)
        per_1000 = dt / args.clips * 1000 * (args.seconds / 4.0)
        rows.append((w, dt, cpu, args.clips / dt, TARGET_S_PER_1000 / per_1000, m))
    # cpu_s: processor time of all processes; on an otherwise idle machine the wall time is about cpu_s / workers.
    print(
        f"{'workers':>7} {'wall_s':>8} {'cpu_s':>8} {'clips/s':>8} {'target/actual':>13}  measures over the first clips"
    )
    for w, dt, cpu, rate, ratio, m in rows:
        ms = json.dumps({k: round(v, 5) for k, v in m.items()})
        print(f"{w:>7} {dt:8.1f} {cpu:8.1f} {rate:8.1f} {ratio:13.2f}  {ms}")
    print(
        f"setup {args.setup}, families: {', '.join(SynthConfig(setup=args.setup).families)}; target: "
        f"{args.clips} x {args.seconds} s clips < "
        f"{TARGET_S_PER_1000 * args.clips / 1000:.0f} s (ratio > 1 meets it)"
    )


if __name__ == "__main__":
    main()
