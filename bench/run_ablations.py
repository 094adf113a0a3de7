"""Equal-budget ablation study (Sec. 5.2, Table 2 layout): the full model and each ablation, trained with
the same data, configuration, seed and number of optimizer steps, evaluated on the same test clips
with the same sampler, plus the two trivial baselines and the no-guidance ablation at sampling.

    python bench/run_ablations.py --data data/synth_v1 --steps 200 --batch-size 16 --max-clips 40 \
        --out bench/results_ablations_short

Against the shipped model (the full row as shipped; every ablation trained with its recipe, one flag
changed, to its step count, and scored with the average of the same checkpoints):

    python bench/run_ablations.py --data data/synth_v4 --full-model models/remos-synth --threads 2 \
        --max-clips 28 --samples 2 --out bench/results_ablations_shipped

Re-running resumes the trainings (same run folders) and re-evaluates; `--train-only` only trains, so that
variants can train side by side in separate processes (`--variants V --threads 1` each). Writes OUT.md
and OUT.json; an OUT.json made with the same data, budget and evaluation settings keeps the rows of the
variants not named this time, so a variant can be scored as soon as its training ends (one made with other
settings stops the run before any work, unless `--fresh` replaces it).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parents[1]
VARIANTS = ("full", "no-costxa", "no-reaction-loss", "no-cascade", "no-diffusion")
LABELS = {"full": "ReMoS (ours)", "no-costxa": "w/o CoST-XA", "no-reaction-loss": "w/o reaction loss",
          "no-cascade": "w/o cascading", "no-diffusion": "w/o diffusion", "no-guidance": "w/o spatial guidance"}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True)
    p.add_argument("--runs", default=str(REPO / "runs" / "ablations"))
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--batch-size", type=int, default=16)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--max-clips", type=int, default=40)
    p.add_argument("--samples", type=int, default=2)
    p.add_argument("--ddim-steps", type=int, default=10)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default=str(REPO / "bench" / "results_ablations_short"))
    p.add_argument("--variants", nargs="+", default=list(VARIANTS))
    p.add_argument("--average", type=int, default=1, metavar="K",
                   help="score every variant with the uniform average of its checkpoints at the K steps --steps, "
                        "--steps - E, ..., E = --average-every (the shipped model's recipe); 1: the weights at --steps")
    p.add_argument("--average-every", type=int, default=200, metavar="E")
    p.add_argument("--full-run", default=None, metavar="RUN_DIR",
                   help="take the full model from this run's checkpoint at --steps instead of training it, and "
                        "train every ablation with this run's configuration (training is deterministic in "
                        "(seed, step)); --batch-size and --lr are then the run's")
    p.add_argument("--full-model", default=None, metavar="MODEL_DIR",
                   help="the full row is this exported model as shipped (e.g. models/remos-synth); every ablation "
                        "is trained with its training configuration (one flag changed) to its step count and "
                        "scored with the average of the same checkpoints its weights average; replaces --steps, "
                        "--average, --batch-size and --lr")
    p.add_argument("--train-only", action="store_true", help="train (or resume) the variants, do not evaluate")
    p.add_argument("--fresh", action="store_true",
                   help="replace an OUT.json made with other settings (without it, such a file stops the run)")
    a = p.parse_args()
    torch.set_num_threads(a.threads)

    from remos_sim.eval.baselines import training_means
    from remos_sim.eval.evaluate import EvalConfig, evaluate_checkpoint
    from remos_sim.eval.features import default_extractor_dir, load_extractor
    from remos_sim.eval.table import family_table, markdown_table
    from remos_sim.fileio import write_text_atomic
    from remos_sim.motion.dataset import load_split
    from remos_sim.nn import load_model
    from remos_sim.train.export import average_weights, run_summary
    from remos_sim.train.trainer import TrainConfig, train

    if a.full_run is not None and a.full_model is not None:
        raise SystemExit("--full-run and --full-model both name the full model: give one")
    averaged = [f"step_{a.steps - i * a.average_every:06d}" for i in reversed(range(a.average))]
    if a.full_run is not None or a.full_model is not None:  # every ablation: that configuration, one flag changed
        if a.full_run is not None:
            saved = json.loads((Path(a.full_run) / "train_config.json").read_text())
            data, train_dict = saved["data"], saved["train"]
        else:
            meta = json.loads((Path(a.full_model) / "config.json").read_text())["meta"]
            data, train_dict = meta["data"], meta["train_config"]
            a.steps, averaged = meta["steps"], meta.get("averaged_checkpoints") or [f"step_{meta['steps']:06d}"]
        # a recorded relative path (the committed model card's data/synth_v4) names the folder by its last parts
        recorded, given = Path(data), Path(a.data).resolve()
        tail = given.parts[-len(recorded.parts):]
        if (recorded.resolve() != given) if recorded.is_absolute() else (tail != recorded.parts):
            raise SystemExit(f"{a.full_run or a.full_model} was trained on {data}, not on --data {a.data}")
        base = TrainConfig.from_dict(train_dict)
    else:
        base = TrainConfig(batch_size=a.batch_size, lr=a.lr, foot_after_epoch=1.0, max_steps=a.steps)
    out = Path(a.out)
    settings = ("data", "steps", "max_clips", "samples", "ddim_steps", "full_run", "full_model")
    before = None  # the OUT.json whose rows of variants not named this time are kept: only with the same settings
    if out.with_suffix(".json").is_file() and not a.train_only:
        before = json.loads(out.with_suffix(".json").read_text())
        differ = [f"{k} {before['args'].get(k)} -> {vars(a)[k]}" for k in settings
                  if before["args"].get(k) != vars(a)[k]]
        if differ and not a.fresh:
            raise SystemExit(f"{out.with_suffix('.json')} was made with other settings ({', '.join(differ)}): "
                             "give another --out, or --fresh to replace it")
        if differ:
            before = None
    costs = {}
    for v in a.variants:
        if v == "full" and a.full_model is not None:
            costs[v] = {"steps": a.steps, "model": a.full_model, "averaged_checkpoints": averaged,
                        "train_seconds": meta["train_seconds"]}
            continue
        if v == "full" and a.full_run is not None:
            run = Path(a.full_run)
        else:
            run = Path(a.runs) / v
            if not (run / "checkpoints" / f"step_{a.steps:06d}").is_dir():  # checkpoints every 50 steps
                cfg = dataclasses.replace(base, ablation=None if v == "full" else v, max_steps=a.steps,
                                          time_limit=None, checkpoint_every=50)
                train(cfg, a.data, run)
        cks = [run / "checkpoints" / name for name in averaged]
        missing = [str(c) for c in cks if not c.is_dir()]
        if missing:
            raise SystemExit(f"{v}: no checkpoint(s) {', '.join(missing)} to average")
        costs[v] = {"steps": a.steps, "checkpoints": [str(c) for c in cks], "averaged_checkpoints": averaged}
        if (run / "log.jsonl").is_file():
            costs[v]["train_seconds"] = round(run_summary(run, upto_step=a.steps)["train_seconds"], 1)
        print(v, costs[v], flush=True)
    if a.train_only:
        return 0

    clips = load_split(a.data, "test")
    means = training_means(load_split(a.data, "train")[::10])  # the fair baselines' statistics, as in ship_model
    ex = load_extractor(default_extractor_dir())
    rows: dict = {}
    labels: dict[str, list] = {}  # variant -> the rows its scoring made (the full model's: baselines too)
    gt = None
    for v in a.variants:
        if "model" in costs[v]:
            model, _ = load_model(costs[v]["model"])
        else:
            model, _ = load_model(costs[v]["checkpoints"][-1])
            average_weights(model, costs[v]["checkpoints"])
        names = [(v, "spatial")] + ([("no-guidance", "none")] if v == "full" else [])
        for label, guidance in names:
            ecfg = EvalConfig(samples=a.samples, steps=a.ddim_steps, guidance=guidance, max_clips=a.max_clips,
                              baselines=label == "full")
            r = evaluate_checkpoint(model, clips, ex, ecfg, name=LABELS[label], means=means)
            gt = r["rows"].pop("GT")
            rows.update(r["rows"])
            labels.setdefault(v, []).extend(r["rows"])
            print(label, json.dumps(r["rows"][LABELS[label]]), flush=True)
    commands = {v: "python " + " ".join(sys.argv) for v in a.variants}
    kept = set(before.get("labels", {})) - set(labels) if before is not None else set()  # scored before
    for v in kept:
        labels[v], costs[v], commands[v] = before["labels"][v], before["train"][v], before["commands"][v]
        rows.update({k: before["rows"][k] for k in labels[v]})
    order = [v for v in VARIANTS if v in labels]
    commands = {v: commands[v] for v in order}
    results = {"rows": {"GT": gt, **{k: rows[k] for v in order for k in labels[v]}},
               "train": {v: costs[v] for v in order}, "labels": {v: labels[v] for v in order},
               "commands": commands, "args": vars(a),
               "machine": f"{platform.machine()}, torch {torch.__version__} (torch threads: see each command)"}
    write_text_atomic(out.with_suffix(".json"), json.dumps(results, indent=2) + "\n", overwrite=True)
    times = ", ".join(f"{LABELS[v]} {c['train_seconds'] / 60:.0f} min" for v, c in results["train"].items()
                      if "train_seconds" in c) or "not recorded"
    md = [
        f"# Ablations, equal budget ({a.steps} steps of batch {base.batch_size} each)", "",
        *([f"Weights: the uniform average of each variant's checkpoints {', '.join(averaged)}"
           + (f" (the full row: `{a.full_model}` as shipped, whose weights are that average of its run)."
              if a.full_model else "."), ""] if len(averaged) > 1 else []),
        f"Data `{a.data}`; test split, {a.max_clips} clips spread over it; DDIM {a.ddim_steps} steps, {a.samples} "
        f"samples per actor; each variant trained with the same configuration (d_model {base.d_model}, "
        f"{base.layers} layers, {base.heads} heads, window {base.window}, face_actor {base.face_actor}, "
        f"window_frame {base.window_frame}), "
        f"seed {base.seed}, lr {base.lr}, batch {base.batch_size}. Machine: {results['machine']}. "
        + ("Command:" if len(set(commands.values())) == 1 else "Commands (rows scored as their trainings ended):"), "",
        "```", *dict.fromkeys(commands.values()), "```", "",
        f"Training wall time to step {a.steps}, as each run logged it (runs that trained side by side shared the "
        f"cores, so this is no speed comparison): {times}.", "",
        markdown_table(results), "",
        *([by_family, ""] if (by_family := family_table(results)) else []),
    ]
    write_text_atomic(out.with_suffix(".md"), "\n".join(md), overwrite=True)
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
