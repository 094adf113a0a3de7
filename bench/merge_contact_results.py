"""Merge contact-guidance results of runs over disjoint clip sets, with 95 % intervals over clips.

  python bench/merge_contact_results.py A/contact_guidance.json B/contact_guidance.json -o OUT

Each input is what ``bench_contact_guidance.py compare`` wrote (the same modes and settings, other clips).
Per set name and mode: the mean over all clips of each metric (each clip: the mean over its samples) with
a bootstrap 95 % interval over clips (2,000 resamples, seed 0), its ratio to ``none``, and the contact
fidelity pooled over every clip and sample (counts summed). FID is left out: it is not a mean over clips
(each input reports its own).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from remos_sim.eval.metrics import bootstrap_mean  # noqa: E402
from remos_sim.fileio import write_text_atomic  # noqa: E402

COUNTS = ("planned_frames", "recalled_near", "recalled_touch", "touch_events_near", "touch_events_touch",
          "matched_near", "matched_touch")
KEYS = ("inter_person_penetration_mm", "inter_person_penetration_unplanned_mm", "ground_penetration_mm",
        "foot_skating_mm", "residual_force_N",
        "residual_torque_Nm", "tracking_error_mm", "fell", "contact_recall_touch", "contact_recall_near",
        "contact_precision_touch", "kin_contact_recall_touch", "mpjpe_mm", "seconds")


def pooled(counts: list[dict]) -> dict:
    tot = {k: sum(c[k] for c in counts) for k in COUNTS}
    share = lambda a, b: tot[a] / tot[b] if tot[b] else None  # noqa: E731
    return {**tot, "recall_touch": share("recalled_touch", "planned_frames"),
            "recall_near": share("recalled_near", "planned_frames"),
            "precision_touch": share("matched_touch", "touch_events_touch"),
            "precision_near": share("matched_near", "touch_events_near")}


def merge(inputs: list[dict]) -> dict:
    sets: dict = {}
    for res in inputs:
        for name, r in res.items():
            if name.startswith("_"):
                continue
            s = sets.setdefault(name, {"clips": 0, "samples": r["samples"], "per_clip": {}, "fidelity": {},
                                       "by_family": {}})
            s["clips"] += r["clips"]
            for mode, rows in r["per_clip"].items():
                s["per_clip"].setdefault(mode, []).extend(rows)
            for mode, fr in r["contact_fidelity"].items():
                s["fidelity"].setdefault(mode, []).append(fr["pooled"])
                for fam, c in fr["by_family"].items():
                    s["by_family"].setdefault(mode, {}).setdefault(fam, []).append(c)
    out = {}
    for name, s in sets.items():
        modes = {}
        for mode, rows in s["per_clip"].items():
            modes[mode] = {k: bootstrap_mean([r.get(k, np.nan) for r in rows])
                           for k in KEYS if any(k in r for r in rows)}
        out[name] = {"clips": s["clips"], "samples": s["samples"], "modes": modes,
                     "fidelity": {m: pooled(c) for m, c in s["fidelity"].items()},
                     "fidelity_by_family": {m: {f: pooled(c) for f, c in fams.items()}
                                            for m, fams in s["by_family"].items()}}
    return out


def table(merged: dict, sources: list[str]) -> str:
    lines = ["# Contact guidance with contact seeking, merged runs", "",
             "Merged from: " + ", ".join(f"`{s}`" for s in sources) + " (`python bench/merge_contact_results.py "
             + " ".join(sources) + " -o ...`).", "",
             "Each cell: the mean over clips (each clip: the mean over its samples) [95 % bootstrap interval over "
             "clips]; ratio = mode / none.", ""]
    pct = lambda v: "-" if v is None else f"{100 * v:.0f} %"  # noqa: E731
    for name, r in merged.items():
        cols = list(r["modes"])
        base = r["modes"].get("none")
        lines += [f"## {name} ({r['clips']} clips x {r['samples']} samples)", "",
                  "| metric | " + " | ".join(cols) + " |", "|---" * (1 + len(cols)) + "|"]
        for k in KEYS:
            if not any(k in r["modes"][m] for m in cols):  # a key newer than the runs merged
                continue
            cells = []
            for m in cols:
                v = r["modes"][m].get(k)
                if v is None or not np.isfinite(v[0]):
                    cells.append("-")
                    continue
                ratio = ""
                if base is not None and m not in ("none", "reference") and base.get(k) and base[k][0]:
                    ratio = f" ({v[0] / base[k][0]:.2f}x)"
                cells.append(f"{v[0]:.3g} [{v[1]:.3g}, {v[2]:.3g}]{ratio}")
            lines.append(f"| {k} | " + " | ".join(cells) + " |")
        lines += ["", "Contact fidelity pooled over clips and samples (+-0.15 s; touch = MuJoCo contacts with "
                  "normal force, near = within 1 cm or MuJoCo):", "",
                  "| row | touch recall | touch precision | near recall | near precision | planned frames |",
                  "|---|---|---|---|---|---|"]
        for m, p in r["fidelity"].items():
            lines.append(f"| {m} | {pct(p['recall_touch'])} | {pct(p['precision_touch'])} | {pct(p['recall_near'])} | "
                         f"{pct(p['precision_near'])} | {p['planned_frames']} |")
        fams = sorted({f for fm in r["fidelity_by_family"].values() for f in fm})
        lines += ["", "Touch recall / touch precision by family:", "", "| row | " + " | ".join(fams) + " |",
                  "|---" * (1 + len(fams)) + "|"]
        for m, fm in r["fidelity_by_family"].items():
            lines.append(f"| {m} | " + " | ".join(
                f"{pct(fm[f]['recall_touch'])} / {pct(fm[f]['precision_touch'])}" if f in fm else "-" for f in fams)
                + " |")
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("inputs", nargs="+", help="contact_guidance.json files of bench_contact_guidance.py compare")
    p.add_argument("-o", "--out", required=True, help="output folder (contact_guidance_merged.md/.json)")
    a = p.parse_args()
    merged = merge([json.loads(Path(f).read_text()) for f in a.inputs])
    text = table(merged, a.inputs)
    print(text)
    out = Path(a.out)
    write_text_atomic(out / "contact_guidance_merged.md", text + "\n", overwrite=True)
    write_text_atomic(out / "contact_guidance_merged.json", json.dumps(merged, indent=2) + "\n", overwrite=True)


if __name__ == "__main__":
    main()
