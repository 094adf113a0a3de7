"""Equal-budget ablation study (Sec. 5.2, Table 2 layout): the full model and each ablation, trained with
the same data, configuration, seed and number of optimizer steps, evaluated on the same test clips
with the same sampler, plus the two trivial baselines and the no-guidance ablation at sampling.

    python bench/run_ablations.py --data data/synth_v1 --steps 200 --batch-size 16 --max-clips 40 \
        --out bench/results_ablations_short

Against the shipped model (the full row as shipped; every ablation trained with its recipe, one flag
changed, to its step count, and scored with the average of the same checkpoints):

    python bench/run_ablations.py --data data/synth_v4 --full-model models/remos-synth --threads 2 \
        --max-clips 28 --samples 2 --out bench/results_ablations_shipped

With the shipped model's recipe (its schedule, augmentation and noise schedule; trained from scratch at a
short budget), the full model and the closest ablation with two seeds each (their rows pool both seeds'
samples; a row per seed beside them):

    python bench/run_ablations.py --data data/synth_real --recipe models/remos-synth --steps 250 \
        --warmup-steps 25 --lr 1e-3 --variants full no-costxa --seeds 0 1 --max-clips 40 \
        --out bench/results_ablations_real

Re-running resumes the trainings (same run folders) and re-evaluates; `--train-only` only trains, so that
variants can train side by side in separate processes (`--variants V --threads 1` each). Writes OUT.md
and OUT.json; an OUT.json made with the same data, budget and evaluation settings keeps the rows of the
variants not named this time, so a variant can be scored as soon as its training ends (one made with other
settings stops the run before any work, unless `--fresh` replaces it).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import platform
import sys
from pathlib import Path

import numpy as np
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
    p.add_argument("--lr", type=float, default=None, help="Adam's base LR (default 1e-3; with --recipe: its own)")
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
    p.add_argument("--recipe", default=None, metavar="MODEL_OR_RUN_DIR",
                   help="train every variant from scratch with this exported model's (or run's) training "
                        "configuration, to --steps with --warmup-steps (its init_from dropped)")
    p.add_argument("--warmup-steps", type=int, default=None, help="with --recipe: the cosine warm-up steps")
    p.add_argument("--seeds", type=int, nargs="+", default=[0],
                   help="train every named variant with each seed (runs RUNS/V, RUNS/V-seedS for S > 0); "
                        "with several, the variant's row pools all seeds' samples and a row per seed follows")
    p.add_argument("--train-only", action="store_true", help="train (or resume) the variants, do not evaluate")
    p.add_argument("--fresh", action="store_true",
                   help="replace an OUT.json made with other settings (without it, such a file stops the run)")
    a = p.parse_args()
    torch.set_num_threads(a.threads)

    from remos_sim.eval.baselines import training_means
    from remos_sim.eval.evaluate import EvalConfig, evaluate_checkpoint, score
    from remos_sim.eval.features import default_extractor_dir, load_extractor
    from remos_sim.eval.table import family_table, markdown_table
    from remos_sim.fileio import write_text_atomic
    from remos_sim.motion.dataset import load_split
    from remos_sim.nn import load_model
    from remos_sim.resources import portable_paths
    from remos_sim.train.export import average_weights, run_summary
    from remos_sim.train.trainer import TrainConfig, train

    if sum(x is not None for x in (a.full_run, a.full_model, a.recipe)) > 1:
        raise SystemExit("--full-run, --full-model and --recipe each name the configuration: give one")
    if a.seeds != [0] and (a.full_run is not None or a.full_model is not None):
        raise SystemExit("--seeds trains the full model too: give --recipe, not --full-run or --full-model")
    averaged = [f"step_{a.steps - i * a.average_every:06d}" for i in reversed(range(a.average))]
    recipe = a.full_run or a.full_model or a.recipe
    if recipe is not None:  # every ablation: that configuration, one flag changed
        if (Path(recipe) / "train_config.json").is_file():  # a run folder
            saved = json.loads((Path(recipe) / "train_config.json").read_text())
            data, train_dict = saved["data"], saved["train"]
        else:
            meta = json.loads((Path(recipe) / "config.json").read_text())["meta"]
            data, train_dict = meta["data"], meta["train_config"]
            if a.full_model is not None:
                a.steps, averaged = meta["steps"], meta.get("averaged_checkpoints") or [f"step_{meta['steps']:06d}"]
        # a recorded relative path (the committed model card's data/synth_v4) names the folder by its last parts
        recorded, given = Path(data), Path(a.data).resolve()
        tail = given.parts[-len(recorded.parts):]
        if (recorded.resolve() != given) if recorded.is_absolute() else (tail != recorded.parts):
            raise SystemExit(f"{recipe} was trained on {data}, not on --data {a.data}")
        base = TrainConfig.from_dict(train_dict)
        if a.recipe is not None:
            base = dataclasses.replace(base, init_from=None, max_steps=a.steps, lr=a.lr or base.lr,
                                       warmup_steps=base.warmup_steps if a.warmup_steps is None else a.warmup_steps)
    else:
        base = TrainConfig(batch_size=a.batch_size, lr=a.lr or 1e-3, foot_after_epoch=1.0, max_steps=a.steps)
    out = Path(a.out)
    settings = ("data", "steps", "max_clips", "samples", "ddim_steps", "full_run", "full_model", "recipe",
                "warmup_steps", "lr")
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
        costs[v] = {"steps": a.steps, "averaged_checkpoints": averaged, "seeds": a.seeds, "checkpoints": [],
                    "train_seconds": []}
        for seed in a.seeds:
            if v == "full" and a.full_run is not None:
                run = Path(a.full_run)
            else:
                run = Path(a.runs) / (v if seed == 0 else f"{v}-seed{seed}")
                if not (run / "checkpoints" / f"step_{a.steps:06d}").is_dir():  # checkpoints every 50 steps
                    cfg = dataclasses.replace(base, ablation=None if v == "full" else v, max_steps=a.steps,
                                              time_limit=None, checkpoint_every=50, seed=seed)
                    train(cfg, a.data, run)
            cks = [run / "checkpoints" / name for name in averaged]
            missing = [str(c) for c in cks if not c.is_dir()]
            if missing:
                raise SystemExit(f"{v}: no checkpoint(s) {', '.join(missing)} to average")
            costs[v]["checkpoints"].append([str(c) for c in cks])
            if (run / "log.jsonl").is_file():
                costs[v]["train_seconds"].append(round(run_summary(run, upto_step=a.steps)["train_seconds"], 1))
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
            models = [load_model(costs[v]["model"])[0]]
        else:
            models = []
            for cks in costs[v]["checkpoints"]:
                model, _ = load_model(cks[-1])
                average_weights(model, cks)
                models.append(model)
        names = [(v, "spatial")] + ([("no-guidance", "none")] if v == "full" else [])
        for label, guidance in names:
            ecfg = EvalConfig(samples=a.samples, steps=a.ddim_steps, guidance=guidance, max_clips=a.max_clips,
                              baselines=label == "full")
            kept: dict = {}  # pooled_samples' per-seed samples and the clips they are of
            r = evaluate_checkpoint(models, clips, ex, ecfg, name=LABELS[label], means=means,
                                    sampler=functools.partial(pooled_samples, keep=kept))
            gt = r["rows"].pop("GT")
            if len(models) > 1:
                r["rows"][LABELS[label]]["seeds"] = costs[v]["seeds"]
                for seed, samples in zip(costs[v]["seeds"], kept["per_seed"], strict=True):
                    r["rows"][f"{LABELS[label]}, seed {seed}"] = score(kept["clips"], samples, ex, ecfg)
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
    results = portable_paths(results)  # the run folders repository-relative: the file names no machine folder
    write_text_atomic(out.with_suffix(".json"), json.dumps(results, indent=2) + "\n", overwrite=True)
    def minutes(c) -> str:  # one wall time per seed (a number: one run, as older results recorded it)
        t = c.get("train_seconds")
        return " + ".join(f"{x / 60:.0f}" for x in (t if isinstance(t, list) else [t])) + " min"

    seeds = "; ".join(f"{LABELS[v]} {', '.join(map(str, c.get('seeds', [0])))}" for v, c in results["train"].items())
    several = any(len(c.get("seeds", [0])) > 1 for c in results["train"].values())
    times = ", ".join(f"{LABELS[v]} {minutes(c)}" for v, c in results["train"].items()
                      if c.get("train_seconds")) or "not recorded"
    md = [
        f"# Ablations, equal budget ({a.steps} steps of batch {base.batch_size} each)", "",
        *([f"Weights: the uniform average of each variant's checkpoints {', '.join(averaged)}"
           + (f" (the full row: `{a.full_model}` as shipped, whose weights are that average of its run)."
              if a.full_model else "."), ""] if len(averaged) > 1 else []),
        f"Data `{a.data}`; test split, {a.max_clips} clips spread over it; DDIM {a.ddim_steps} steps, {a.samples} "
        f"samples per actor; each variant trained with the same configuration (d_model {base.d_model}, "
        f"{base.layers} layers, {base.heads} heads, window {base.window}, face_actor {base.face_actor}, "
        f"window_frame {base.window_frame}), "
        f"lr {base.lr} ({base.lr_schedule} schedule, {base.warmup_steps} warm-up steps), batch {base.batch_size}, "
        f"swap {base.swap}, zero_snr {base.zero_snr}; training seeds: {seeds}. "
        + ("A variant trained with several seeds: its row pools all seeds' samples (the interval is over clips), "
           "a row per seed follows it. " if several else "")
        + f"Machine: {results['machine']}. "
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


def pooled_samples(models, clips, cfg, callback=None, *, keep: dict):
    """eval.evaluate.model_samples for several seeds' models: each samples every clip (the same sampling seeds)
    and a clip's (S * len(models), N, J, 3) samples pool them; `keep` gets ``per_seed`` (each model's samples
    per clip) and ``clips`` (the clips they are of)."""
    from remos_sim.eval.evaluate import model_samples

    runs = [model_samples(m, clips, cfg) for m in models]
    keep.update(per_seed=[r[0] for r in runs], clips=clips)
    return [np.concatenate(x) for x in zip(*keep["per_seed"], strict=True)], float(np.mean([r[1] for r in runs]))


if __name__ == "__main__":
    raise SystemExit(main())
