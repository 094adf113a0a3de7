"""Two touch predictors side by side: validation recall and precision on data sets, and their calls on the
real CMU actor.

  python bench/compare_touch.py --predictor shipped=models/touch-synth --predictor real=build/touch-real \
      --data data/synth_v4 data/synth_real [--cmu ../shared/data/cmu_pairs] [--max-clips N] [--jitter] [--out DIR]

For every predictor and data set: the per-frame recall and precision of the called-for pairs on DATA/val
(remos_sim.train.touch.touch_scores: the predictor's threshold, +-0.15 s), pooled and per family; with
``--jitter`` also on the same clips with each actor's posture jittered (one seeded draw of the default
``PostureJitter`` per clip, remos_sim.train.touch.jittered_clips: a lean, a root off the hip centre). On the
CMU pair (each person as the actor in turn): the pairs each predictor calls for, with their frames and
peak probability (in 18_01/19_01 both right hands shake at the meeting: a right predictor calls
``reactor:right_hand|actor:right_hand`` there). Writes touch_compare.md/.json under --out when given.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from remos_sim.fileio import write_text_atomic  # noqa: E402


def calls(pred, clip) -> list[dict]:
    """The pairs `pred` calls for on `clip`'s actor: name, first and last frame, frames, peak probability."""
    prob = pred.predict(clip.actor, clip.skeleton, clip.fps)
    on = prob > pred.cfg.threshold
    out = []
    for k in np.flatnonzero(on.any(0)):
        f = np.flatnonzero(on[:, k])
        out.append({"pair": pred.cfg.pairs[k], "first": int(f[0]), "last": int(f[-1]), "frames": int(len(f)),
                    "peak": round(float(prob[:, k].max()), 3)})
    return out


def main() -> None:
    import torch

    from remos_sim.motion.dataset import list_split, load_pair, spread
    from remos_sim.nn.touch import load_touch
    from remos_sim.train.touch import DEFAULT_POSTURE, jittered_clips, touch_scores

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--predictor", action="append", required=True, metavar="NAME=DIR", help="a predictor folder")
    p.add_argument("--data", nargs="+", default=[], help="data set folders with a val/ split")
    p.add_argument("--max-clips", type=int, default=None, help="score this many val clips spread over the split")
    p.add_argument("--cmu", default=str(REPO.parent / "shared" / "data" / "cmu_pairs"), help="18_01.bvh, 19_01.bvh")
    p.add_argument("--no-cmu", dest="cmu", action="store_const", const=None)
    p.add_argument("--jitter", action="store_true", help="also score each val set with the actors' postures jittered")
    p.add_argument("--out", default=None, help="folder for touch_compare.md/.json")
    a = p.parse_args()
    torch.set_num_threads(1)
    preds = {}
    for item in a.predictor:
        name, sep, folder = item.partition("=")
        if not sep:
            raise SystemExit(f"error: --predictor takes NAME=DIR, got {item!r}")
        preds[name] = load_touch(folder)
    res: dict = {"predictors": dict(i.split("=", 1) for i in a.predictor), "val": {}, "cmu": {}}
    lines = ["# Touch predictors side by side", "",
             f"Command: `python bench/compare_touch.py {' '.join(sys.argv[1:])}`", "",
             "Validation (threshold, +-0.15 s): recall / precision, pooled and per family.", ""]
    sets = []
    for data in a.data:
        val = [load_pair(q) for q in spread(list_split(data, "val"), a.max_clips)]
        sets.append((data, f"{data}/val ({len(val)} clips)", val))
        if a.jitter:
            sets.append((f"{data} jittered", f"{data}/val ({len(val)} clips), postures jittered",
                         jittered_clips(val, DEFAULT_POSTURE)))
    for data, title, val in sets:
        res["val"][data] = {n: touch_scores(pr, val) for n, pr in preds.items()}
        fams = sorted({f for s in res["val"][data].values() for f in s["by_family"]})
        lines += [f"## {title}", "", "| predictor | pooled | " + " | ".join(fams) + " |",
                  "|---" * (2 + len(fams)) + "|"]

        def cell(s) -> str:
            r, q = s["recall"], s["precision"]
            return f"{'-' if r is None else f'{r:.3f}'} / {'-' if q is None else f'{q:.3f}'}"

        for n, s in res["val"][data].items():
            lines.append(f"| {n} | {cell(s['pooled'])} | " + " | ".join(cell(s["by_family"][f]) if f in s["by_family"]
                                                                         else "-" for f in fams) + " |")
        lines.append("")
    if a.cmu:
        from remos_sim.motion.convert import convert_bvh
        from remos_sim.nn.checkpoint import SHIPPED_CHECKPOINT, load_model
        from remos_sim.sampling import fit_to_model

        model = load_model(SHIPPED_CHECKPOINT)[0]  # the actor as sampling sees it (fingers from its arms)
        d = Path(a.cmu)
        lines += ["## The CMU pair, each person as the actor", ""]
        for actor, partner in (("18_01", "19_01"), ("19_01", "18_01")):
            clip = fit_to_model(convert_bvh(d / f"{actor}.bvh", d / f"{partner}.bvh"), model)
            res["cmu"][actor] = {n: calls(pr, clip) for n, pr in preds.items()}
            for n, cs in res["cmu"][actor].items():
                said = "; ".join(f"`{c['pair']}` frames {c['first']}-{c['last']} ({c['frames']}, peak {c['peak']})"
                                 for c in cs) or "no touch"
                lines.append(f"- actor {actor} ({clip.num_frames} frames), {n}: {said}")
        lines.append("")
    text = "\n".join(lines)
    print(text)
    if a.out:
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out / "touch_compare.md", text + "\n", overwrite=True)
        write_text_atomic(out / "touch_compare.json", json.dumps(res, indent=2) + "\n", overwrite=True)


if __name__ == "__main__":
    main()
