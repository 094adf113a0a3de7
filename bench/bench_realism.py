"""Realism of the synthetic handshake against real capture (the CMU pair 18_01 / 19_01).

    python bench/bench_realism.py                       # 80 handshake clips of 4 s, real setup
    python bench/bench_realism.py --clips 200 --seconds 6 --setup v4 --out bench/results_realism_v4.md

Converts the CMU pair with the project's BVH converter (read at run time from ../shared/data/cmu_pairs,
never copied) and generates `--clips` handshake clips (test seeds), then measures both the same way
(:mod:`remos_sim.synth.realism`): per walking person the peak walking speed, step length, cadence, pelvis
height oscillation and arm swing; per person the offered wrist's height below the shoulder when the hands
meet and the skeleton's proportions (pelvis height, shoulders over it, arm and leg length); per pair the
start gap, the approach (both persons' paths to the meeting), where the partner stands at the meeting
(ahead of the actor and aside), the time from arrival to the hands meeting, and how each person leaves.
Prints and writes a Markdown table with each CMU value, the synthetic 5-95 % range, and whether the CMU
value is inside it (for the leaving mode: whether at least 5 % of the synthetic persons leave the same
way).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from remos_sim.fileio import write_text_atomic
from remos_sim.motion.convert import ConvertConfig, convert_bvh
from remos_sim.synth import SPLIT_SEEDS, SynthConfig, generate_clip, realism

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu_pairs"
GAIT = (("speed", "walking speed (peak) [m/s]"), ("step_length", "step length [m]"),
        ("cadence", "cadence [steps/min]"), ("pelvis_bob", "pelvis height oscillation [m]"),
        ("arm_swing", "arm swing (wrist fore-aft range) [m]"))
PERSON = (("offer_drop", "offered wrist below the shoulder at the meeting [arm lengths]"),
          ("pelvis_z", "pelvis height [m]"), ("shoulder_above_pelvis", "shoulders above the pelvis [m]"),
          ("arm", "arm, shoulder to wrist [m]"), ("leg", "leg, hip to ankle [m]"))


def measures(clip) -> tuple[list[dict], list[dict], dict]:
    """Per-person gait measures of the persons who walk, both persons' proportions and offered hand height,
    and the pair's meeting measures."""
    names = clip.skeleton.joint_names
    gaits = [realism.person_gait(x, clip.fps, names) for x in (clip.actor, clip.reactor)]
    m = realism.meeting(clip.actor, clip.reactor, clip.fps, names)
    walkers = [vars(g) for g in gaits if g.speed > realism.WALKING]
    people = [{**vars(realism.proportions(x, names)), "offer_drop": d}
              for x, d in zip((clip.actor, clip.reactor), m.offer_drop, strict=True)]
    pair = {"start_gap": m.start_gap, "approach": sum(m.approach), "arrival_to_contact": m.arrival_to_contact_s,
            "meet_ahead": m.meet_ahead, "meet_side": abs(m.meet_side)}
    return walkers, people, {**pair, "leave": list(m.leave)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", type=int, default=80)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--setup", default="real", choices=("real", "v4"))
    ap.add_argument("--out", type=Path, default=Path("bench/results_realism.md"))
    args = ap.parse_args()
    t0 = time.perf_counter()
    cmu = convert_bvh(SHARED / "18_01.bvh", SHARED / "19_01.bvh", config=ConvertConfig(fps=20.0))
    cmu_walk, cmu_person, cmu_pair = measures(cmu)
    cfg = SynthConfig(seconds=args.seconds, setup=args.setup)
    syn_walk, syn_person, syn_pair = [], [], []
    for i in range(args.clips):
        w, q, p = measures(generate_clip("handshake", SPLIT_SEEDS["test"][0] + i, cfg))
        syn_walk += w
        syn_person += q
        syn_pair.append(p)
    rows = []

    def row(label, cmu_vals, syn_vals, fmt="{:.3f}"):
        syn = np.asarray([v for v in syn_vals if np.isfinite(v)])
        lo, hi = (np.percentile(syn, 5), np.percentile(syn, 95)) if len(syn) else (np.nan, np.nan)
        for who, v in cmu_vals:
            ok = bool(np.isfinite(v) and lo <= v <= hi)
            rows.append(f"| {label} | {who} | {fmt.format(v)} | {fmt.format(lo)} - {fmt.format(hi)} | {len(syn)} | "
                        f"{'yes' if ok else 'NO'} |")

    cmu_people = [("A" if i == 0 else "B", g) for i, g in enumerate(cmu_walk)]
    for key, label in GAIT:
        row(label, [(who, g[key]) for who, g in cmu_people], [g[key] for g in syn_walk])
    for key, label in PERSON:
        row(label, [(who, q[key]) for who, q in zip("AB", cmu_person, strict=True)], [q[key] for q in syn_person])
    row("start gap [m]", [("pair", cmu_pair["start_gap"])], [p["start_gap"] for p in syn_pair])
    row("approach, both paths to the meeting [m]", [("pair", cmu_pair["approach"])], [p["approach"] for p in syn_pair])
    row("partner ahead at the meeting [m]", [("pair", cmu_pair["meet_ahead"])], [p["meet_ahead"] for p in syn_pair])
    row("partner aside at the meeting [m]", [("pair", cmu_pair["meet_side"])], [p["meet_side"] for p in syn_pair])
    row("arrival to hands meeting [s]", [("pair", cmu_pair["arrival_to_contact"])],
        [p["arrival_to_contact"] for p in syn_pair], "{:+.2f}")
    leaves = [m for p in syn_pair for m in p["leave"]]
    share = {m: leaves.count(m) / len(leaves) for m in realism.LEAVE_MODES}
    for who, mode in zip("AB", cmu_pair["leave"], strict=True):
        rows.append(f"| leaves | {who} | {mode} | " + ", ".join(f"{k} {v:.0%}" for k, v in share.items())
                    + f" | {len(leaves)} | {'yes' if share[mode] >= 0.05 else 'NO'} |")
    head = ["| measure | CMU person | CMU value | synthetic 5-95 % | synthetic n | inside |",
            "|---|---|---|---|---|---|"]
    text = "\n".join(
        [f"# Realism: CMU 18_01/19_01 against {args.clips} synthetic handshakes ({args.setup} setup, "
         f"{args.seconds:g} s, 20 fps)", "", *head, *rows, "",
         f"Made by `python bench/bench_realism.py --clips {args.clips} --seconds {args.seconds:g} --setup "
         f"{args.setup} --out {args.out}` in {time.perf_counter() - t0:.0f} s (load average "
         f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)."])
    print(text)
    write_text_atomic(args.out, text + "\n", overwrite=True)


if __name__ == "__main__":
    main()
