"""Tracking throughput: MuJoCo C (serial, the C tracker with inverse_dynamics=False) against the
MuJoCo Warp batch (clips as worlds) on a device. Prints simulated seconds per wall second and the ratio.

    python bench/bench_mjwarp.py --pair PAIR.npz --worlds 64 --frames 40 --device cuda:0

The clips are windows of one pair file (persons swapped on every other one, so bodies differ per
world). Retargeting (CPU, the same for both) is timed apart and left out of the ratio. The C number is
measured on `--c-clips` clips and scaled per clip. Writes a JSON line to --out where given.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pair", required=True, help="pair file (.npz) to cut clips from")
    p.add_argument("--worlds", type=int, default=16)
    p.add_argument("--frames", type=int, default=20)
    p.add_argument("--c-clips", type=int, default=4, help="clips timed on MuJoCo C")
    p.add_argument("--device", default=None)
    p.add_argument("--out", default=None)
    a = p.parse_args()

    from remos_sim.motion.clip import load_pair
    from remos_sim.physics.mjwarp_backend import MjwarpConfig, prepare, resolve_device, track_prepared
    from remos_sim.physics.tracker import TrackConfig, track

    c = load_pair(a.pair)
    N = c.actor.shape[0]
    clips = []
    for w in range(a.worlds):
        s = (w * 7) % max(1, N - a.frames)
        x, y = c.actor[s : s + a.frames], c.reactor[s : s + a.frames]
        clips.append(c.replace(actor=x, reactor=y) if w % 2 == 0 else c.replace(actor=y, reactor=x))
    cfg = TrackConfig(inverse_dynamics=False)
    device = resolve_device(a.device)
    t = time.perf_counter()
    preps = [prepare([cl.actor.astype(np.float64), cl.reactor.astype(np.float64)], cl.skeleton, cl.fps, cfg)
             for cl in clips]
    t_prep = time.perf_counter() - t
    backend = MjwarpConfig(device=device, record_contacts=True)
    # warm-up (kernel compilation) on two worlds
    track_prepared(preps[:2], [c.skeleton] * 2, [c.fps] * 2, cfg, backend)
    t = time.perf_counter()
    res = track_prepared(preps, [c.skeleton] * len(preps), [c.fps] * len(preps), cfg, backend)
    t_w = time.perf_counter() - t
    sim_s = sum(r.sim_seconds for r in res)
    t = time.perf_counter()
    c_res = [track(cl, cfg) for cl in clips[: a.c_clips]]
    t_c = time.perf_counter() - t
    sim_c = sum(r.sim_seconds for r in c_res)
    rec = {"device": device, "worlds": a.worlds, "frames": a.frames, "retarget_s_per_clip": t_prep / len(preps),
           "mjwarp_sim_s_per_wall_s": sim_s / t_w, "mujoco_c_sim_s_per_wall_s": sim_c / t_c,
           "speedup": (sim_s / t_w) / (sim_c / t_c), "mjwarp_wall_s": t_w,
           "unstable_worlds": int(sum(r.unstable_frame >= 0 for r in res))}
    print(f"device {device}: {a.worlds} worlds x {a.frames} frames")
    print(f"  MuJoCo Warp batch : {rec['mjwarp_sim_s_per_wall_s']:8.2f} sim s / wall s  ({t_w:.1f} s)")
    print(f"  MuJoCo C serial   : {rec['mujoco_c_sim_s_per_wall_s']:8.2f} sim s / wall s  (1 core)")
    print(f"  ratio             : {rec['speedup']:8.2f} x   (retarget {rec['retarget_s_per_clip']:.2f} s/clip, apart)")
    if a.out:
        with open(a.out, "a") as f:
            f.write(json.dumps(rec) + "\n")


if __name__ == "__main__":
    main()
