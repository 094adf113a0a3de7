"""Seconds per training step (body + hand stage, forward + backward + Adam) for candidate model sizes,
side by side in one run, and the peak resident memory of the process.

    python bench/bench_train_sizes.py --data data/synth_v1 --steps 6 --threads 1
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

import torch


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True)
    p.add_argument("--steps", type=int, default=6)
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--sizes", nargs="+", default=["64x2", "96x2", "64x3"], help="d_model x layers")
    p.add_argument("--bf16", action="store_true")
    a = p.parse_args()
    torch.set_num_threads(a.threads)

    from remos_sim.diffusion.schedule import NoiseSchedule
    from remos_sim.motion.dataset import load_split
    from remos_sim.nn import build_model
    from remos_sim.train.data import WindowData
    from remos_sim.train.trainer import TrainConfig, _Stepper

    clips = load_split(a.data, "train")[:200]
    data = WindowData(clips, window=20, stride=5)
    rows = []
    for size in a.sizes:
        d, layers = (int(x) for x in size.split("x"))
        cfg = TrainConfig(max_steps=1, d_model=d, layers=layers, bf16=a.bf16, batch_size=a.batch_size)
        torch.manual_seed(0)
        m = build_model(cfg.model_config(clips[0].skeleton))
        st = _Stepper(m, NoiseSchedule.from_config(m.config), cfg, True)
        opt = torch.optim.Adam(m.parameters())
        ts = []
        for i in range(a.steps + 1):
            b = data.batch(i, a.batch_size, 0)
            t0 = time.perf_counter()
            out = st.losses(b, foot_on=True)
            opt.zero_grad()
            out["loss"].backward()
            opt.step()
            ts.append(time.perf_counter() - t0)
        med = statistics.median(ts[1:])  # the first step pays one-time costs
        rows.append((size, m.num_parameters(), med, 3600 / med))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    print(f"batch {a.batch_size}, window 20, {a.threads} thread(s), bf16={a.bf16}; peak RSS {peak:.2f} GB")
    print(f"{'size':>6} {'params':>9} {'s/step':>7} {'steps/h':>8} {'ratio':>6}")
    for size, n, med, sph in rows:
        print(f"{size:>6} {n:>9,} {med:>7.2f} {sph:>8.0f} {med / rows[0][2]:>6.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
