"""Contact-aware retargeting and the grasp levers, measured on the tracked reference reactor (issue 18).

    python bench/bench_touch_retarget.py --dir DATA/test --per-family 5 --out bench/results/touch_retarget
    python bench/bench_touch_retarget.py --dir DATA/test --levers --families handshake,pull --per-family 6

For the first `--per-family` clips ``<family>_<seed>.npz`` of `--dir` (by name), the reference pair is
tracked with plain retargeting (``touch none``) and with contact-aware retargeting onto the clip's planned
contacts (``touch planned``, :func:`remos_sim.physics.retarget.close_touches`), as given and with the
reactor moved `--shift` metres (default 0.03) straight back from the actor (its mean pelvis direction), so
that its hands fall short. ``--levers`` instead tracks plain retargeting under variants of the hand
contact model (:class:`remos_sim.physics.mjcf.HumanoidConfig`: friction and condim, soft contact, finger
gains) and the contact-aware closure under variants of its press and weight.

Pooled per family (:mod:`remos_sim.physics.fidelity`): the strict MuJoCo-contact recall (planned frames in
which the planned reactor/actor hand is in MuJoCo contact, with normal force > 0, with the planned part in
that very frame), the same within +-0.15 s, the strict near recall (within 1 cm), the touch precision
(+-0.15 s), the median person-contact normal force over the planned frames [N], the mean error of the
body joints (fingers left out) of actor and reactor against their input [mm], instabilities and falls.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

FAMILIES = "handshake,high_five,push,dance,spar,pull"


def moved_back(actor: np.ndarray, reactor: np.ndarray, metres: float) -> np.ndarray:
    """(N, J, 3) the reactor's joints moved horizontally `metres` away from the actor."""
    x = np.asarray(reactor, np.float64).copy()
    if metres:
        d = x[:, 0, :2].mean(0) - np.asarray(actor)[:, 0, :2].mean(0)
        x[..., :2] += metres * d / np.linalg.norm(d)
    return x


def measure(clip, reactor: np.ndarray, cfg, touch: str) -> dict:
    """Counts and errors of one tracked pair (module doc)."""
    from remos_sim.physics.fidelity import FidelityConfig, clip_planned_contacts, contact_fidelity
    from remos_sim.physics.tracker import track_arrays

    planned = clip_planned_contacts(clip)
    t0 = time.perf_counter()
    r = track_arrays([clip.actor, reactor], clip.skeleton, clip.fps, cfg,
                     touch=planned if touch == "planned" and planned else None)
    wall = time.perf_counter() - t0
    rec = r.contacts.select(r.contacts.near | (r.contacts.force > 0))  # a MuJoCo contact has normal force
    kw = dict(num_frames=clip.num_frames, fps=clip.fps, skeleton=clip.skeleton)
    strict = contact_fidelity(rec, planned, config=FidelityConfig(tolerance_s=0.0), **kw)
    tol = contact_fidelity(rec, planned, **kw)
    person = ~rec.near & (rec.part2 != "ground")
    force = [float(rec.force[person & (rec.frame == n)].sum()) for c in planned for n in range(c.start, c.end)]
    body = ~np.asarray(clip.skeleton.hand)
    err = np.linalg.norm(r.sim_positions - r.input_positions, axis=-1)[:, :, body].mean(axis=(1, 2)) * 1000.0
    return {"planned": strict.planned_frames, "touch0": strict.recalled_touch, "near0": strict.recalled_near,
            "touch": tol.recalled_touch, "events": tol.touch_events_touch, "matched": tol.matched_touch,
            "force": force, "err_actor": float(err[0]), "err_reactor": float(err[1]),
            "unstable": int(r.unstable_frame >= 0), "falls": int((r.fall_frame >= 0).sum()), "seconds": wall}


def pooled(rows: list[dict]) -> dict:
    def share(a: str, b: str) -> float:
        n = sum(r[b] for r in rows)
        return sum(r[a] for r in rows) / n if n else float("nan")

    force = [f for r in rows for f in r["force"]]
    return {"clips": len(rows), "planned": sum(r["planned"] for r in rows), "touch0": share("touch0", "planned"),
            "touch": share("touch", "planned"), "near0": share("near0", "planned"),
            "precision": share("matched", "events"), "force_median_n": float(np.median(force)) if force else 0.0,
            "err_actor": float(np.mean([r["err_actor"] for r in rows])),
            "err_reactor": float(np.mean([r["err_reactor"] for r in rows])),
            "unstable": sum(r["unstable"] for r in rows), "falls": sum(r["falls"] for r in rows)}


def _pct(v: float) -> str:
    return "-" if v != v else f"{100 * v:.0f} %"


def table(results: dict[str, dict[str, dict]]) -> str:
    """Markdown: one row per (variant, family)."""
    lines = ["| variant | family | clips | planned frames | MuJoCo recall, same frame | MuJoCo recall +-0.15 s | "
             "near recall, same frame | touch precision | median force [N] | body err actor / reactor [mm] | "
             "unstable | falls |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for variant, fams in results.items():
        for fam, p in fams.items():
            lines.append(f"| {variant} | {fam} | {p['clips']} | {p['planned']} | {_pct(p['touch0'])} | "
                         f"{_pct(p['touch'])} | {_pct(p['near0'])} | {_pct(p['precision'])} | "
                         f"{p['force_median_n']:.1f} | {p['err_actor']:.2f} / {p['err_reactor']:.2f} | "
                         f"{p['unstable']} | {p['falls']} |")
    return "\n".join(lines)


def variants(levers: bool, shift: float) -> dict[str, tuple]:
    """name -> (TrackConfig, touch, shift [m])."""
    from remos_sim.physics.retarget import RetargetConfig
    from remos_sim.physics.tracker import TrackConfig

    base = TrackConfig()
    if not levers:
        return {"plain": (base, "none", 0.0), "contact-aware": (base, "planned", 0.0),
                f"plain, reactor {100 * shift:.0f} cm back": (base, "none", shift),
                f"contact-aware, reactor {100 * shift:.0f} cm back": (base, "planned", shift)}
    h = base.humanoid
    hum = {"hand friction 2 / torsional 0.05, condim 6": dict(hand_friction=(2.0, 0.05, 0.001), hand_condim=6),
           "soft hand contact (solref 0.04, solimp 0.8-0.95 over 1 cm)":
               dict(hand_solref=(0.04, 1.0), hand_solimp=(0.8, 0.95, 0.01, 0.5, 2.0)),
           "finger gains x4": dict(finger_kp_scale=4.0)}
    rt = {"contact-aware, press 0": dict(touch_press=0.0), "contact-aware, press 4 mm": dict(touch_press=0.004),
          "contact-aware, weight 20": dict(touch_weight=20.0)}
    out = {"plain": (base, "none", 0.0)}
    out.update({f"plain, {k}": (dataclasses.replace(base, humanoid=dataclasses.replace(h, **v)), "none", 0.0)
                for k, v in hum.items()})
    out["contact-aware (default: press 2 mm, weight 5)"] = (base, "planned", 0.0)
    out.update({k: (dataclasses.replace(base, retarget=RetargetConfig(**v)), "planned", 0.0) for k, v in rt.items()})
    return out


def main() -> None:
    from remos_sim.motion.clip import load_pair

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dir", type=Path, required=True, help="a folder of synthetic clips (a test split)")
    ap.add_argument("--families", default=FAMILIES)
    ap.add_argument("--per-family", type=int, default=5)
    ap.add_argument("--shift", type=float, default=0.03, help="the reactor moved back this far [m] (default 0.03)")
    ap.add_argument("--levers", action="store_true", help="the hand contact model and closure variants instead")
    ap.add_argument("--out", type=Path, help="write OUT.md and OUT.json")
    args = ap.parse_args()
    results: dict[str, dict[str, dict]] = {}
    for name, (cfg, touch, shift) in variants(args.levers, args.shift).items():
        results[name] = {}
        for fam in args.families.split(","):
            rows = []
            for p in sorted(args.dir.glob(f"{fam}_*.npz"))[: args.per_family]:
                clip = load_pair(p)
                rows.append(measure(clip, moved_back(clip.actor, clip.reactor, shift), cfg, touch))
            if rows:
                results[name][fam] = pooled(rows)
                print(name, fam, json.dumps(results[name][fam]), flush=True)
    text = table(results)
    print(text)
    if args.out:
        from remos_sim.fileio import write_text_atomic

        cmd = " ".join(["python bench/bench_touch_retarget.py", "--dir DATA/test", f"--families {args.families}",
                        f"--per-family {args.per_family}", f"--shift {args.shift}"] + (["--levers"] if args.levers
                                                                                       else []))
        write_text_atomic(args.out.with_suffix(".md"), f"# Contact-aware retargeting (issue 18)\n\nCommand: `{cmd} "
                          f"--out {args.out}`\n\n{__doc__.split(chr(10) + chr(10), 1)[1]}\n{text}\n", overwrite=True)
        write_text_atomic(args.out.with_suffix(".json"), json.dumps(results, indent=1), overwrite=True)


if __name__ == "__main__":
    main()
