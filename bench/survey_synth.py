"""Survey of `track` on the synthetic families: tracking error, residual force, falls, stability, hand contacts.

    python bench/survey_synth.py                      # 3 test clips per family from data/synth_final/test
    python bench/survey_synth.py --dir DIR --per-family 5 --families dance,spar --json survey.json
    python bench/survey_synth.py --feasibility          # input red flags over every clip of the folder
    python bench/survey_synth.py --touch none           # plain retargeting (default: contact-aware, as track does)

For every clip (the first `--per-family` files ``<family>_<seed>.npz`` of the folder, by name) it runs
``track(clip, TrackConfig(touch=...))`` and prints one row per clip and a mean row per family:
tracking error per person [mm] (mean over all frames; STATS.json's ``tracking_error_mm`` covers only
the frames before an instability), residual force [% body weight] (mean), tracked share
(frames within 0.5 m), falls and the unstable frame, and the planned hand-contact frames found in the
simulation (a contact or near contact between a capsule of the planned hand and of the planned part,
as in tests/test_track_synth.py), and of them the frames with a MuJoCo contact with normal force ("touch").

``--feasibility`` tracks nothing: per family it counts the persons whose input asks for what no humanoid
with human joint ranges and friction can do (the reasons for large residuals and errors):
hips turning more than 90 degrees against a planted foot (leg twist beyond the hip and knee ranges),
a horizontal pelvis acceleration above 1 g (more than friction gives), a downward one above 1 g
(faster than free fall). Accelerations are second differences of the pelvis at the clip's frame rate.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from remos_sim.synth.families import FAMILY_MODULES


def contact_coverage(clip, result) -> tuple[int, int, int]:
    """(planned contact frames, planned frames where the planned hand touches the planned part, of them the
    frames with a MuJoCo contact of the two with normal force > 0): :func:`physics.fidelity.planned_frames_found`."""
    from remos_sim.physics.fidelity import clip_planned_contacts, planned_frames_found

    return planned_frames_found(result.contacts, clip_planned_contacts(clip), clip.skeleton)


def survey_clip(path: Path, touch: str = "none") -> dict:
    from remos_sim.motion.clip import load_pair
    from remos_sim.physics.simfile import track_stats
    from remos_sim.physics.tracker import TrackConfig, track

    clip = load_pair(path)
    t0 = time.perf_counter()
    r = track(clip, TrackConfig(touch=touch))
    wall = time.perf_counter() - t0
    s = track_stats(r, clip.skeleton)
    planned, found, touched = contact_coverage(clip, r)
    row = {"clip": path.stem, "family": path.stem.rsplit("_", 1)[0], "frames": int(clip.num_frames)
           if hasattr(clip, "num_frames") else int(clip.actor.shape[0]), "unstable_frame": r.unstable_frame,
           "planned": planned, "found": found, "touch": touched, "seconds": wall}
    err = r.tracking_error_mm  # (P, N) over every frame: after an instability the frozen frames count too
    for i, who in enumerate(s["persons"]):
        t = s["tracking"][who]
        row[who] = {"error_mm": float(err[i].mean()), "error_max_mm": float(err[i].max()),
                    "residual_bw": t["residual_force_share_of_weight"]["mean"], "tracked": t["tracked_share"],
                    "fall": t["fall_frame"]}
    return row


def _fmt(row: dict) -> str:
    a, b = row["actor"], row["reactor"]
    cov = f"{row['found']}/{row['touch']}/{row['planned']}" if row["planned"] else "-"
    falls = sum(int(p["fall"] >= 0) for p in (a, b))
    return (f"{row['clip']:24s} err {a['error_mm']:6.1f} {b['error_mm']:6.1f} mm  res {100 * a['residual_bw']:5.1f} "
            f"{100 * b['residual_bw']:5.1f} %BW  tracked {a['tracked']:.2f} {b['tracked']:.2f}  falls {falls}  "
            f"unstable {row['unstable_frame']:3d}  contacts {cov:>11s}  {row['seconds']:.1f}s")


def family_table(rows: list[dict]) -> str:
    """A Markdown table with one row per family (means over its clips; falls and instabilities counted)."""
    lines = ["| family | clips | err actor [mm] | err reactor [mm] | max err [mm] | residual actor [% BW] | "
             "residual reactor [% BW] | tracked | falls | unstable | hand contact frames found | "
             "of them MuJoCo touch |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for fam in dict.fromkeys(r["family"] for r in rows):
        rs = [r for r in rows if r["family"] == fam]

        def m(who, key, rs=rs):
            return float(np.mean([r[who][key] for r in rs]))

        mx = max(max(r["actor"]["error_max_mm"], r["reactor"]["error_max_mm"]) for r in rs)
        falls = sum(int(r[w]["fall"] >= 0) for r in rs for w in ("actor", "reactor"))
        unst = sum(int(r["unstable_frame"] >= 0) for r in rs)
        planned, found = sum(r["planned"] for r in rs), sum(r["found"] for r in rs)
        touch = sum(r["touch"] for r in rs)
        cov = f"{found}/{planned} ({found / planned:.0%})" if planned else "none planned"
        cov += f" | {touch}/{planned} ({touch / planned:.0%})" if planned else " | -"
        tracked = min(min(r["actor"]["tracked"], r["reactor"]["tracked"]) for r in rs)
        lines.append(f"| {fam} | {len(rs)} | {m('actor', 'error_mm'):.1f} | {m('reactor', 'error_mm'):.1f} | "
                     f"{mx:.0f} | {100 * m('actor', 'residual_bw'):.1f} | {100 * m('reactor', 'residual_bw'):.1f} | "
                     f"{tracked:.2f} | {falls} | {unst} | {cov} |")
    return "\n".join(lines)


def feasibility_flags(x: np.ndarray, skeleton, fps: float) -> dict[str, float]:
    """Red flags of one person's joint positions (N, J, 3) [m] (see the module doc)."""
    names = skeleton.joint_names
    hips = x[:, names.index("left_hip")] - x[:, names.index("right_hip")]
    hip_yaw = np.unwrap(np.arctan2(hips[:, 1], hips[:, 0]))
    twist = 0.0
    for a, t in zip(skeleton.ankles, skeleton.toes, strict=True):
        foot = x[:, t] - x[:, a]
        foot_yaw = np.unwrap(np.arctan2(foot[:, 1], foot[:, 0]))
        planted = x[:, a, 2] < x[:, a, 2].min() + 0.01  # the ankle at its stance height
        edges = np.flatnonzero(np.diff(np.r_[0, planted.astype(int), 0]))
        for s0, s1 in zip(edges[::2], edges[1::2], strict=True):  # each planted run [s0, s1)
            rel = (hip_yaw[s0:s1] - hip_yaw[s0]) - (foot_yaw[s0:s1] - foot_yaw[s0])
            twist = max(twist, float(np.abs(rel).max()))
    acc = np.diff(x[:, 0], 2, axis=0) * fps * fps
    g = 9.81
    return {"twist_deg": float(np.degrees(twist)),
            "pelvis_horizontal_g": float(np.linalg.norm(acc[:, :2], axis=-1).max() / g) if len(acc) else 0.0,
            "pelvis_down_g": float(-acc[:, 2].min() / g) if len(acc) else 0.0}


def feasibility_table(folder: Path, families: list[str]) -> str:
    """A Markdown table: per family, persons with each red flag (and the largest value)."""
    from remos_sim.motion.clip import load_pair

    lines = ["| family | persons | hips turn > 90 deg on a planted foot (max) | pelvis horizontal > 1 g (max) | "
             "pelvis down > 1 g (max) |", "|---|---|---|---|---|"]
    for fam in families:
        flags = []
        for p in sorted(folder.glob(f"{fam}_*.npz")):
            clip = load_pair(p)
            for x in (clip.actor, clip.reactor):
                if x is not None:
                    flags.append(feasibility_flags(np.asarray(x, np.float64), clip.skeleton, clip.fps))
        if not flags:
            continue
        col = {k: np.array([f[k] for f in flags]) for k in flags[0]}
        tw, h, d = col["twist_deg"], col["pelvis_horizontal_g"], col["pelvis_down_g"]
        lines.append(f"| {fam} | {len(flags)} | {(tw > 90).sum()} ({tw.max():.0f} deg) | {(h > 1).sum()} "
                     f"({h.max():.1f} g) | {(d > 1).sum()} ({d.max():.1f} g) |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dir", type=Path, default=Path("data/synth_final/test"))
    ap.add_argument("--per-family", type=int, default=3)
    ap.add_argument("--families", default=",".join(FAMILY_MODULES), help="comma-separated (default: every family)")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows here")
    ap.add_argument("--feasibility", action="store_true", help="only the input red flags, every clip of --dir")
    ap.add_argument("--touch", choices=("none", "planned"), default="planned",
                    help="planned (the default, as `remos-sim track`): retarget both persons contact-aware onto the "
                    "clip's planned contacts; none: plain retargeting")
    args = ap.parse_args()
    if args.feasibility:
        print(feasibility_table(args.dir, args.families.split(",")))
        return
    rows = []
    for fam in args.families.split(","):
        paths = sorted(args.dir.glob(f"{fam}_*.npz"))[: args.per_family]
        for p in paths:
            row = survey_clip(p, args.touch)
            print(_fmt(row), flush=True)
            rows.append(row)
    print()
    print(family_table(rows))
    if args.json:
        from remos_sim.fileio import write_text_atomic

        write_text_atomic(args.json, json.dumps(rows, indent=1), overwrite=True)


if __name__ == "__main__":
    main()
