"""How much a marginal tracking run depends on rounding: the input perturbed by 1 micrometre, a few times.

    python bench/track_sensitivity.py [--clips dance_2000003,spar_2000018,...] [--repeats 3] [--sigma 1e-6]

A run that tips over on a rounding difference (another CPU's BLAS kernels, another MuJoCo build) shows
here as a wide spread of the tracking error between runs whose inputs differ by `sigma` [m] of Gaussian
noise. Each clip is run with the current defaults and with the pre-physics4 settings (no feed-forward
torque bound, no root feedback bound, no root armature), side by side: mean error per person [mm]
(min-max over the runs), unstable runs and falls.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

DEFAULT_CLIPS = "handshake_2000014,dance_2000003,dance_2000017,spar_2000004,spar_2000011,spar_2000018"


def main() -> None:
    from remos_sim.motion.clip import load_pair
    from remos_sim.physics.mjcf import HumanoidConfig
    from remos_sim.physics.tracker import TrackConfig, track

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dir", type=Path, default=Path("data/synth_final/test"))
    ap.add_argument("--clips", default=DEFAULT_CLIPS)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sigma", type=float, default=1e-6, help="input noise [m]")
    args = ap.parse_args()
    configs = {
        "now": TrackConfig(),
        "before": TrackConfig(torque_limit_scale=1e6, root_feedback_limit=1e9,
                              humanoid=HumanoidConfig(root_armature=0.0)),
    }
    print(f"{'clip':20s} {'settings':8s} {'actor err [mm]':>16s} {'reactor err [mm]':>18s} unstable falls")
    for name in args.clips.split(","):
        clip = load_pair(args.dir / f"{name}.npz")
        for label, cfg in configs.items():
            errs, unstable, falls = [], 0, 0
            for k in range(args.repeats):
                rng = np.random.default_rng(k)
                noisy = clip.replace(actor=clip.actor + rng.normal(0, args.sigma, clip.actor.shape).astype(np.float32),
                                     reactor=clip.reactor + rng.normal(0, args.sigma, clip.reactor.shape)
                                     .astype(np.float32)) if k else clip
                r = track(noisy, cfg)
                errs.append(r.tracking_error_mm.mean(axis=1))
                unstable += int(r.unstable_frame >= 0)
                falls += int((r.fall_frame >= 0).any())
            e = np.array(errs)
            cols = [f"{e[:, i].min():7.1f}-{e[:, i].max():<7.1f}" for i in range(e.shape[1])]
            print(f"{name:20s} {label:8s} {cols[0]:>16s} {cols[1]:>18s} {unstable:4d}/{args.repeats} "
                  f"{falls:3d}/{args.repeats}", flush=True)


if __name__ == "__main__":
    main()
