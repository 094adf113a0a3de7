"""What the training data says of the reactor given the actor: nearest-neighbour reactors on a held-out split.

    python bench/bench_retrieval.py --data data/synth_real --out bench/results/retrieval_test   # 120 test clips
    python bench/bench_retrieval.py --data data/synth_real --split val --max-clips 40 --k 10

For every clip of ``--split`` (``--max-clips`` spread over it, as ``remos-sim eval`` takes them), the reactors
of the ``--k`` training windows whose actors moved most like the clip's (:mod:`remos_sim.eval.retrieval`:
every training clip, both roles, whole-clip windows of the clip's length) are its neighbours. Rows: the first
``--samples`` neighbours as samples (an empirical sample of the data's conditional distribution; what a model
that samples it faithfully scores) and the mean of the k (its conditional mean); beside them the trivial
baselines of ``remos-sim eval`` (their statistics from every 10th training clip). Scored with
:func:`remos_sim.eval.evaluate.score` (MPJPE over all joints, FID and Diversity with the shipped feature
extractor), 95 % bootstrap intervals over clips; MPJPE by family and its ratio to the mirrored actor at the
mean place (issue 20's bar: 0.6). Prints Markdown and writes ``--out PREFIX`` .md and .json.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from _report import add_report_arguments, check_report, command_line, write_report  # noqa: E402

from remos_sim.errors import InputError, RemosError  # noqa: E402
from remos_sim.eval.evaluate import SHADOW_WALK  # noqa: E402

MIRRORED = "Mirrored actor (mean place)"


def retrieval_rows(train, clips, *, k: int, samples: int) -> dict[str, list[np.ndarray]]:
    """{row: [(S, N, J, 3) world reactors per clip]}: the first `samples` of the k nearest, and their mean."""
    from remos_sim.eval.retrieval import MotionBank

    banks: dict[int, MotionBank] = {}
    one, mean = [], []
    for c in clips:
        if c.num_frames not in banks:
            banks[c.num_frames] = MotionBank.from_clips(train, c.skeleton, c.num_frames)
        bank = banks[c.num_frames]
        idx = bank.nearest(c.actor, k)
        one.append(np.stack([bank.reactor(c.actor, i) for i in idx[:samples]]))
        mean.append(bank.reactor(c.actor, idx)[None])
    return {f"Nearest training reactors ({samples} of the {k} nearest)": one, f"Mean of the {k} nearest": mean}


def run(data: Path, split: str, *, max_clips: int | None, k: int, samples: int, seed: int = 0) -> dict:
    from remos_sim.eval.baselines import training_means
    from remos_sim.eval.evaluate import EvalConfig, baseline_samples, ground_truth_row, score
    from remos_sim.eval.features import load_extractor
    from remos_sim.motion.clip import load_pair
    from remos_sim.motion.dataset import list_split, spread

    t0 = time.perf_counter()
    train = [load_pair(p) for p in list_split(data, "train")]
    clips = [load_pair(p) for p in spread(list_split(data, split), max_clips)]
    if not clips:
        raise InputError(f"{data}/{split}: no clips")
    extractor = load_extractor(REPO / "models" / "features-synth")
    cfg = EvalConfig(samples=samples, seed=seed)
    methods = retrieval_rows(train, clips, k=k, samples=samples)
    methods.update(baseline_samples(clips, training_means(train[::10])))
    rows = {"GT": ground_truth_row(clips, extractor, cfg)}
    for name, s in methods.items():
        rows[name] = score(clips, s, extractor, cfg)
    return {"rows": rows, "clips": len(clips), "data": str(data), "split": split,
            "k": k, "samples": samples, "train_clips": len(train), "seconds": time.perf_counter() - t0}


def markdown(result: dict, command: str) -> str:
    from remos_sim.eval.table import markdown_table

    rows = result["rows"]
    mirrored = rows[MIRRORED]
    families = sorted(mirrored.get("mpjpe_by_family", {}))
    lines = [f"# Nearest-neighbour reactors on `{result['data']}/{result['split']}`", "", f"`{command}`", "",
             f"{result['clips']} clips; the bank: {result['train_clips']} training clips, both roles; "
             f"{result['samples']} samples per clip; {result['seconds']:.0f} s.", "",
             markdown_table(result), "",
             "MPJPE [mm] by family [95 % interval over clips], and its ratio to the mirrored actor at the mean "
             "place (issue 20's bar: at most 0.6):", "",
             "| row | " + " | ".join(families) + " |", "|---|" + "---|" * len(families)]
    for name, r in rows.items():
        if "mpjpe_by_family" not in r:
            continue
        cells = []
        for f in families:
            lo, hi = r["mpjpe_by_family_ci95"][f] or (float("nan"), float("nan"))
            cells.append(f"{r['mpjpe_by_family'][f]:.0f} [{lo:.0f}, {hi:.0f}] "
                         f"({r['mpjpe_by_family'][f] / mirrored['mpjpe_by_family'][f]:.2f})")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", "| row | MPJPE [mm] | ratio to the mirrored actor (mean place) "
                  f"| all but {SHADOW_WALK} [mm] | ratio |", "|---|---|---|---|---|"]
    rest_m = mirrored.get("mpjpe_but_shadow_walk", float("nan"))
    for name, r in rows.items():
        if "mpjpe" in r:
            lo, hi = r["mpjpe_ci95"]
            rest = r.get("mpjpe_but_shadow_walk", float("nan"))
            lines.append(f"| {name} | {r['mpjpe']:.1f} [{lo:.1f}, {hi:.1f}] | {r['mpjpe'] / mirrored['mpjpe']:.2f} "
                         f"| {rest:.1f} | {rest / rest_m:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True, help="data set folder (train and --split)")
    ap.add_argument("--split", default="test", help="the held-out split (default test)")
    ap.add_argument("--max-clips", type=int, default=120, help="clips spread over the split (default 120)")
    ap.add_argument("--k", type=int, default=20, help="neighbours (default 20)")
    ap.add_argument("--samples", type=int, default=3, help="neighbours taken as samples (default 3)")
    add_report_arguments(ap, "bench/results/retrieval")
    args = ap.parse_args(argv)
    try:
        if not 1 <= args.samples <= args.k:
            raise RemosError(f"--samples must be in [1, --k], got {args.samples} (k {args.k})")
        if not args.data.is_dir():
            raise RemosError(f"--data {args.data}: no such folder")
        check_report(args.out, overwrite=args.overwrite)
        result = run(args.data, args.split, max_clips=args.max_clips, k=args.k, samples=args.samples)
    except RemosError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    text = markdown(result, command_line("bench_retrieval.py", argv))
    write_report(args.out, result, text, overwrite=args.overwrite, quiet=args.quiet)
    return 0


if __name__ == "__main__":
    sys.exit(main())
