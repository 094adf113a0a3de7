"""Export the shipped checkpoint from its training run, evaluate it on the held-out test split against the
two trivial baselines, and write ``models/remos-synth/{model.safetensors, config.json, MODEL_CARD.md,
RESULTS.md, results.json}``.

    python bench/ship_model.py --run runs/remos-synth --data data/synth_v1 --max-clips 50 --samples 5 --steps 25
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import time
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parents[1]

# The card's section on the next model (issue 20): the options, the commands, what a session must measure.
NEXT_MODEL = """## How to train the next model

- Options of `remos-sim train`, recorded in the checkpoint (the configuration above says which are on here):
  `--conditioning adaln`, `--positions rope`, `--context 40 --context-stride 4`, `--lr-schedule cosine
  --warmup-steps 200` (decays to 0.1x within `--max-steps`), `--no-swap`, `--zero-snr`; left out, each gives the
  paper's setting. The weight EMA (decay 0.999) is what the export ships.
- On a CUDA device, one command trains the paper's size (d 256, 6 layers, 4 heads, batch 64, 18.4 M parameters
  with the options, 11.8 M without) in 9 minutes with bf16 autocast, exports, scores on the validation split and
  runs the MuJoCo Warp benchmark (the fp32 weights are 45-70 MB: store them in bf16 or take a smaller d_model to
  stay under the 20 MB the repository allows):

  ```
  bash bench/train_gpu.sh data/synth_real runs/gpu     # OUT: run/, model/, val.json, mjwarp.json, summary.json
  ```

- On this CPU, a training continues where it stopped when its command is run again (the cosine schedule's
  `--max-steps` is part of the run: to train on past it, start a new run with `--init-from` its last checkpoint),
  then re-run `bench/ship_model.py`.
  bf16 autocast is about 5x slower than fp32 at d_model 64 on this CPU (measured: 14 s against 2.9 s a step, one
  thread), so CPU trainings run in fp32.
- Decide on the validation split with intervals, never on the test split.
"""


def _normalization(mc: dict) -> str:
    """The model card's sentence on the normalized frame of a checkpoint's config."""
    if mc.get("window_frame"):
        text = ("one rigid frame per window, not in the paper: translated by the actor's root at the window's "
                "first frame (on the floor), so both persons keep their trajectories (the paper, Sec. 5.1, "
                "translates every frame by the actor's root); fingers relative to their wrist")
    else:
        text = "Sec. 5.1 (actor root at the origin at every frame, fingers relative to their wrist)"
    if mc.get("face_actor"):
        return text + ("; each window turned about Z so that the actor faces +X (`face_actor`, not in the paper: "
                       "the synthetic pairs stand at any heading).")
    return text + "; no rotation (the paper's)."


def _options(mc: dict) -> str:
    """The model card's line on the step conditioning, the positions and the actor context of a config."""
    body = mc["body"]
    cond = ("adaptive layer norm: the step shifts, scales and gates every norm before each attention (not in "
            "the paper)" if body.get("conditioning") == "adaln" else "added after the attention (the paper)")
    pos = ("rotary frame positions and joint embeddings on every attention's queries and keys (not in the paper)"
           if body.get("positions") == "rope" else "sinusoids added at the input (the paper)")
    fps = 20.0
    ctx = (f"the body stage also sees the actor {mc['context'] / fps:g} s before and after each window, every "
           f"{mc['context_stride']}th frame, as memory tokens ({(2 * mc['context'] + mc['window']) / fps:g} s in all; "
           "not in the paper)" if mc.get("context") else "the window alone (the paper)")
    return f"- Diffusion step: {cond}. Positions: {pos}. Actor context: {ctx}."


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", default=str(REPO / "runs" / "remos-synth"))
    p.add_argument("--data", required=True)
    p.add_argument("--out", default=str(REPO / "models" / "remos-synth"))
    p.add_argument("--max-clips", type=int, default=50)
    p.add_argument("--samples", type=int, default=5)
    p.add_argument("--steps", type=int, default=25)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--average", type=int, default=1, metavar="K",
                   help="ship the average of the weights of the run's last K checkpoints (default 1: the last)")
    p.add_argument("--windows", choices=("fuse", "chain"), default="fuse",
                   help="how the evaluation joins the windows of a clip")
    p.add_argument("--no-guidance-row", action="store_true",
                   help="also evaluate the same checkpoint without spatial guidance (the sampling-time ablation)")
    p.add_argument("--compare", action="append", default=[], metavar="NAME=DIR",
                   help="also evaluate this checkpoint (e.g. the previous shipped one, copied aside) with the same "
                        "clips, seeds and sampler, as the row NAME (repeatable)")
    p.add_argument("--notes", default=None, metavar="NOTES.md",
                   help="a Markdown section appended to the model card (limitations, how the run was made)")
    a = p.parse_args()
    torch.set_num_threads(a.threads)

    from remos_sim.eval.evaluate import EvalConfig, evaluate_checkpoint
    from remos_sim.eval.features import default_extractor_dir, load_extractor
    from remos_sim.eval.table import family_table, markdown_table
    from remos_sim.fileio import write_text_atomic
    from remos_sim.motion.dataset import dataset_info, load_split
    from remos_sim.nn import load_model
    from remos_sim.train.export import export_model, run_summary

    out = export_model(a.run, a.out, average=a.average, overwrite=True)
    model, meta = load_model(out)
    summary = run_summary(a.run, upto_step=int(meta["step"]))
    clips = load_split(a.data, "test")
    ex = load_extractor(default_extractor_dir())
    t0 = time.time()
    cfg = EvalConfig(samples=a.samples, steps=a.steps, max_clips=a.max_clips, windows=a.windows)
    from remos_sim.eval.baselines import training_means

    means = training_means(load_split(a.data, "train")[::10])
    res = evaluate_checkpoint(model, clips, ex, cfg, name="ReMoS (shipped)", means=means)
    res["mean_place_forward_side_m"] = means.place.tolist()
    if a.no_guidance_row:
        ng = evaluate_checkpoint(model, clips, ex, dataclasses.replace(cfg, guidance="none", baselines=False),
                                 name="w/o spatial guidance")
        res["rows"]["w/o spatial guidance"] = ng["rows"]["w/o spatial guidance"]
    for spec in a.compare:
        cname, _, cdir = spec.partition("=")
        other, _ = load_model(cdir)
        cres = evaluate_checkpoint(other, clips, ex, dataclasses.replace(cfg, baselines=False), name=cname)
        res["rows"][cname] = cres["rows"][cname]
    res["eval_seconds"] = time.time() - t0
    res["data"] = a.data
    table = markdown_table(res)
    machine = f"{platform.machine()} CPU, {torch.get_num_threads()} torch thread(s), torch {torch.__version__}"
    tc = summary["config"]["train"]
    mc = summary["config"]["model"]
    info = dataset_info(a.data)
    size_mb = (out / "model.safetensors").stat().st_size / 1e6
    shown = out.resolve().relative_to(REPO) if out.resolve().is_relative_to(REPO) else out
    res["checkpoint"] = str(shown)
    write_text_atomic(out / "results.json", json.dumps(res, indent=2) + "\n", overwrite=True)
    eval_cmd = (f"remos-sim eval --checkpoint {shown} --data {a.data} --max-clips {a.max_clips} "
                f"--samples {a.samples} --steps {a.steps} --windows {a.windows} -o results.json")
    results_md = "\n".join([
        "# ReMoS (shipped checkpoint) on the held-out synthetic test split", "",
        f"Test split of `{a.data}`, first {res['clips']} clips ({res['frames']} frames), "
        f"{a.samples} samples per actor, DDIM {a.steps} steps, windows joined by `{a.windows}`, spatial guidance "
        "(gamma 1e-3). "
        f"Evaluation took {res['eval_seconds']:.0f} s on "
        f"{machine}.", "",
        table, "",
        *([by_family, ""] if (by_family := family_table(res)) else []),
        "MPJPE split (mean over samples; body / fingers; best of the samples per clip): "
        + "; ".join(f"{k}: {v['mpjpe_body']:.1f} / {v['mpjpe_hands']:.1f} / {v['mpjpe_best']:.1f}"
                    for k, v in res["rows"].items() if "mpjpe_body" in v) + ".", "",
        "MPJPE/MPJVE [mm] over all 52 joints (fingers as absolute positions), every sample against the ground "
        "truth, averaged. FID/Div/MModality on the embeddings of `models/features-synth`. Mean pose: the "
        "training split's mean reactor pose relative to the actor's root in the actor's facing frame, carried along "
        "with the actor. Mirrored actor: the actor reflected "
        "onto a reactor root: (mean place) the training set's mean reactor offset in the actor's heading frame, "
        "which uses nothing of the test reactor; (oracle place) the ground-truth reactor root trajectory, an "
        "advantage the model does not have.", "",
        "Reproduce:", "", "```", "python " + " ".join(sys.argv), eval_cmd, "```", "",
    ])
    row = res["rows"]["ReMoS (shipped)"]
    verdict, compared = [], {spec.partition("=")[0] for spec in a.compare}
    for bname, b in res["rows"].items():
        if bname in ("GT", "ReMoS (shipped)", "w/o spatial guidance") or "mpjpe" not in b or bname in compared:
            continue
        better = [k for k in ("mpjpe", "mpjve", "fid_body", "fid_hands") if b.get(k) is not None
                  and row.get(k) is not None and row[k] < b[k]]
        worse = [k for k in ("mpjpe", "mpjve", "fid_body", "fid_hands") if b.get(k) is not None
                 and row.get(k) is not None and row[k] >= b[k]]
        verdict.append(f"against {bname}: better in {', '.join(better) or 'nothing'}; "
                       f"not better in {', '.join(worse) or 'nothing'}")
    verdict_md = "Reading (computed from the table): " + "; ".join(verdict) + "."
    write_text_atomic(out / "RESULTS.md", results_md + verdict_md + "\n", overwrite=True)
    last, nan = summary["last"], float("nan")
    card = "\n".join([
        "# remos-synth: the shipped ReMoS checkpoint", "",
        "Cascaded diffusion (body stage with CoST-XA, then hand stage with H-XA) that synthesizes the reactor's "
        "52 joints (22 body + 30 finger joints, skeleton `smplh52`) from the actor's motion. "
        "`remos-sim sample` uses it when `--checkpoint` is left out.", "",
        "## Data",
        f"- `{a.data}`: synthetic two-person interactions from `remos-sim synth` "
        f"(families {', '.join(info.get('families', []))}; {info.get('clips', {})} clips of "
        f"{info.get('seconds', '?')} s at {info.get('fps', '?')} fps). Trained on `train`, validated on `val`, "
        "evaluated on `test` (disjoint clips).",
        f"- {summary['config']['train_windows']} training windows of {tc['window']} frames (stride {tc['stride']}), "
        "mirror" + (" and actor/reactor-swap" if tc.get("swap", True) else "") + " augmentation.", "",
        "## Configuration",
        f"- Body and hand stages: d_model {tc['d_model']}, {tc['layers']} decoder layers, {tc['heads']} heads, "
        f"ff x{tc['ff_mult']}, {tc['encoder_layers']} actor-encoder layer(s); window {mc['window']} frames "
        f"(1 s at 20 fps); {model.num_parameters():,} parameters; {size_mb:.1f} MB.",
        _options(mc),
        f"- Diffusion: T = {mc['T']}, linear betas {mc['beta_start']} to {mc['beta_end']}"
        + (", rescaled to zero terminal SNR (Lin et al. 2024, not in the paper: the first sampling step sees pure "
           "noise, as in training)" if mc.get("zero_snr") else "") + "; x0 prediction.",
        "- Weights: " + (f"the uniform average of the last {a.average} checkpoints ("
                         f"{', '.join(meta.get('averaged_checkpoints', []))}; stochastic weight averaging, a "
                         "stand-in for a weight EMA)." if a.average > 1 else
                         "the weight EMA (decay 0.999) at the last checkpoint." if meta.get("weights") == "ema"
                         else "the last checkpoint's."),
        "- Normalization: " + _normalization(mc),
        f"- Loss (Eq. 8-10): lambda_c = lambda_r = lambda_v = 10, lambda_a = lambda_k = lambda_b = 1, lambda_f = 20 "
        f"from epoch {tc['foot_after_epoch']}; Adam lr {tc['lr']}, batch {tc['batch_size']}, "
        + (f"cosine LR to x{tc.get('lr_min_ratio')} over {tc.get('max_steps')} steps after {tc.get('warmup_steps')} "
           "warm-up steps" if tc.get("lr_schedule") == "cosine" else
           f"StepLR x{tc['lr_gamma']} every {tc['lr_step_epochs']} epochs")
        + f"; grad clip {tc['grad_clip']} per stage; seed {tc['seed']}.", "",
        "## Training cost",
        f"- {summary['steps']} optimizer steps ({summary['steps'] / summary['config']['steps_per_epoch']:.2f} epochs) "
        f"in {summary['train_seconds'] / 60:.1f} min wall time on {platform.machine()} CPU (the torch threads: "
        "the command below), a 2-core machine shared with other jobs (so throughput varied).",
        f"- Last logged losses: total {last.get('loss', nan):.4g}, body {last.get('body/loss', nan):.4g}, "
        f"hands {last.get('hands/loss', nan):.4g}; "
        f"validation loss by step: {summary['val_losses'][-6:]}.",
        "- This is a short CPU training (the paper trains ~64K iterations on a GPU); more steps will help. "
        "Resume it with the command below (the same command continues from the last checkpoint), then re-run "
        "`bench/ship_model.py`.", "",
        "## Metrics on the held-out test split", "",
        f"{res['clips']} test clips, {a.samples} samples each, DDIM {a.steps} steps with spatial guidance "
        f"({row.get('seconds_per_clip', float('nan')):.1f} s per 4 s clip for all {a.samples} samples):", "",
        table, "",
        verdict_md, "",
        "## The exact commands", "", "```",
        summary["config"].get("command") or "(command not recorded)",
        "python " + " ".join(sys.argv), "```", "",
    ])
    card += "\n" + NEXT_MODEL
    if a.notes:
        card += "\n" + Path(a.notes).read_text().strip() + "\n"
    write_text_atomic(out / "MODEL_CARD.md", card, overwrite=True)
    print(card)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
