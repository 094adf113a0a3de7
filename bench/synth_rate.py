"""Generation rate of the synthetic generator in one process: N clips of T seconds, every family in turn
(no files written), for timing one version of the code against another (e.g. with farm-bench).

    python bench/synth_rate.py --clips 40 --seconds 4
    python bench/synth_rate.py --clips 20 --seconds 8 --checksum   # also a sha256 of every clip's arrays
    python bench/synth_rate.py --clips 20 --seconds 8 --families handshake+hold_hands_walk high_five+pull
"""

from __future__ import annotations

import argparse
import hashlib
import time

import numpy as np

from remos_sim.synth import SynthConfig, generate_clip, split_plan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", type=int, default=40)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--setup", default="real", choices=("real", "v4"))
    ap.add_argument("--families", nargs="+", default=None, help="families in turn (default the setup's for --seconds)")
    ap.add_argument("--checksum", action="store_true", help="print one sha256 over every clip's actor and reactor")
    args = ap.parse_args()
    cfg = SynthConfig(seconds=args.seconds, setup=args.setup)
    h = hashlib.sha256()
    t0 = time.perf_counter()
    for _, family, seed in split_plan(args.clips, args.families or cfg.families, split="test"):
        c = generate_clip(family, seed, cfg)
        h.update(np.ascontiguousarray(c.actor).tobytes() + np.ascontiguousarray(c.reactor).tobytes())
    dt = time.perf_counter() - t0
    print(f"{args.clips} clips of {args.seconds} s ({args.setup}): {dt:.2f} s, {args.clips / dt:.2f} clips/s"
          + (f", sha256 {h.hexdigest()[:16]}" if args.checksum else ""))


if __name__ == "__main__":
    main()
