"""Contact-feedback guidance: kernel speed, and unguided vs spatial vs contact vs both on real samples.

  python bench/bench_contact_guidance.py kernels
      Time of one guidance step (objective + gradient) with the Warp kernels and with the torch
      reference, per window of W frames and B samples; the ratio torch / warp side by side.

  python bench/bench_contact_guidance.py compare --checkpoint models/remos-synth --data DATA_DIR \
      [--split test] [--clips 8] [--cmu ../shared/data/cmu_pairs] [--steps 25] [--out bench/results]
      [--modes none spatial contact all contact-nosim all-nosim all-noplan all-planned] [--touch predicted]
      For every test clip (and the real CMU actor), samples the reactor each way --modes names (guidance
      none, spatial, contact, all; -nosim: contact guidance without the simulation; -noplan: without a
      touch plan; -planned: the clip's planned contacts as the plan, an oracle), tracks each result in
      MuJoCo, contact-aware on the touch plan its sampling used (physics.retarget.close_touches, as
      `remos-sim run` tracks; rows sampled without a plan, and the reference, on the --touch plan; a
      -noplan row plainly) and reports: inter-person penetration, ground penetration, floating, skating [mm], residual
      force [N] and torque [N m],
      tracking error [mm], MPJPE [mm] (against the clip's reactor), the contact fidelity
      (physics.fidelity: recall and precision of MuJoCo ("touch") and near contacts against the clip's
      planned contacts, or on CMU the contacts of the tracked partner; kin_: of the sampled joints),
      FID (with the shipped feature extractor, where there is one) and seconds per clip, each with its
      ratio to the unguided sampler; the tracked reference reactor is a column of its own ("reference").
      The contact fidelity is also pooled over all clips and samples, and per family.
      Writes contact_guidance.md/.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from remos_sim.fileio import write_text_atomic  # noqa: E402
from remos_sim.guidance import PLACEMENT_GAMMA, GuidanceContext  # noqa: E402
from remos_sim.guidance.contact import ContactGuidance, ContactGuidanceConfig  # noqa: E402
from remos_sim.skeleton import SMPLH22, SMPLH52  # noqa: E402

# A guidance choice, optionally with how contact guidance runs: -nosim (no simulation in the loop, capsule
# statistics only), -noplan (no touch plan: the hand pull and push follow the estimate's own Eq. 4 mask),
# -planned (the clip's planned contacts as the plan: an oracle). Default plan: --touch (predicted).
MODES = ("none", "spatial", "contact", "all", "contact-nosim", "all-nosim", "all-noplan", "all-planned")


# kernels ------------------------------------------------------------------------------------------


def _pair(B: int, W: int, skeleton, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    J = skeleton.num_joints
    a = torch.randn(W, J, 3, generator=g) * 0.25 + torch.tensor([0.0, 0.0, 0.9])
    r = a[None] + torch.tensor([0.15, 0.0, 0.0]) + 0.03 * torch.randn(B, W, J, 3, generator=g)
    return a, r


def bench_kernels(args) -> None:
    from remos_sim.guidance import capsule_terms as ct
    from remos_sim.guidance import warp_kernels as wk

    print("one guidance step = objective + gradient (kinematic terms), median of repeats [ms]")
    print(f"{'skeleton':>9} {'B':>3} {'W':>3} {'torch':>9} {'warp':>9} {'torch/warp':>11}")
    for sk in (SMPLH22,):
        for B in (1, 4, 8):
            W = args.window
            a, r = _pair(B, W, sk)
            root = torch.zeros(B, W, 3)
            ctx = GuidanceContext(actor=a[None].expand(B, W, -1, 3), root_w=root, skeleton=sk, start=0,
                                  fps=20.0)
            times = {}
            for backend in ("torch", "warp"):
                term = ContactGuidance(ContactGuidanceConfig(simulate=False, backend=backend))
                t_all = []
                for _ in range(args.repeats + 2):
                    z = r.clone().requires_grad_(True)
                    t0 = time.perf_counter()
                    (gz,) = torch.autograd.grad(term.objective(z, ctx, torch.tensor([0])), z)
                    t_all.append(time.perf_counter() - t0)
                times[backend] = float(np.median(t_all[2:])) * 1000
            print(f"{sk.name:>9} {B:>3} {W:>3} {times['torch']:9.2f} {times['warp']:9.2f} "
                  f"{times['torch'] / times['warp']:11.2f}")
    print("\npair signed distances alone, smplh52 (63 capsules each), forward + backward [ms]")
    print(f"{'frames':>7} {'pairs':>9} {'torch':>9} {'warp':>9} {'torch/warp':>11}")
    caps = ct.TorchCapsules.from_skeleton(SMPLH52)
    for F in (20, 80):
        a, r = _pair(1, F, SMPLH52)
        times = {}
        for name, mod in (("torch", ct), ("warp", wk)):
            t_all = []
            for _ in range(args.repeats + 2):
                x = r[0].double().requires_grad_(True)
                t0 = time.perf_counter()
                e = caps.endpoints(x)
                sd = mod.pair_signed_distance(*caps.endpoints(a.double()), caps.radius, *e, caps.radius)
                torch.autograd.grad(torch.relu(-sd).pow(2).sum(), x)
                t_all.append(time.perf_counter() - t0)
            times[name] = float(np.median(t_all[2:])) * 1000
        print(f"{F:>7} {F * len(caps) ** 2:>9} {times['torch']:9.2f} {times['warp']:9.2f} "
              f"{times['torch'] / times['warp']:11.2f}")


# compare ------------------------------------------------------------------------------------------


def _terms(mode: str, model, args, clip):
    """(guidance terms, touch plan) of one row: the plan its sampling seeks with (contact and all) and its
    reaction is tracked with (contact-aware retargeting, as the pipeline tracks; a row that samples
    without a plan, none and spatial, is tracked on the --touch plan, as the pipeline's unguided run)."""
    from remos_sim.guidance import guidance_terms
    from remos_sim.sampling import placement_plan, touch_plan

    kind, _, variant = mode.partition("-")

    weights = {}
    for item in (args.contact_weights or "").split(","):
        if item:
            k, v = item.split("=")
            weights[k.strip()] = float(v)
    contact = ContactGuidanceConfig.from_weights(weights, start_t=args.start_t, sim_at=tuple(args.sim_at),
                                                 smooth=args.smooth, simulate=variant != "nosim")
    source = {"noplan": "none", "planned": "planned"}.get(variant, args.touch)
    plan = touch_plan(clip, source)
    terms = guidance_terms(kind, mask_threshold=model.config.mask_threshold, gamma=args.gamma, contact=contact,
                           plan=plan if kind in ("contact", "all") else None,
                           placement=placement_plan(clip, args.placement), placement_gamma=args.placement_gamma)
    return terms, plan


def _metrics(actor, reactor, ref, skeleton, fps, soles_from=None, planned=None, hands=False, touch=None):
    """(metrics, (simulated, kinematic) FidelityResult) of one sample: the physical metrics and the contact
    fidelity against `planned` (physics.plausibility.reaction_physics, tracked contact-aware on the touch
    plan `touch`; ground metrics on the soles of `soles_from`: the reference reactor on synthetic clips,
    the actor on CMU) and its MPJPE [mm]."""
    from remos_sim.eval.metrics import mpjpe
    from remos_sim.physics.plausibility import reaction_physics

    rp = reaction_physics(actor, reactor, skeleton, fps, soles_from=soles_from, planned=planned, hands=hands,
                          touch=touch)
    out = dict(rp.report)
    out["mpjpe_mm"] = mpjpe(reactor, ref) if ref is not None else float("nan")
    return out, (rp.fidelity, rp.kinematic_fidelity)


def _fidelity_table(fid: dict) -> dict:
    """{row: {"pooled": counts and shares, "by_family": {family: ...}}} from {row: [(family, (sim, kin))]}."""
    from remos_sim.physics.fidelity import pool

    out = {}
    for row, items in fid.items():
        fams = sorted({f for f, _ in items})
        out[row] = {
            "pooled": pool(s for _, (s, _) in items).to_dict(),
            "pooled_kinematic": pool(k for _, (_, k) in items).to_dict(),
            "by_family": {f: pool(s for g, (s, _) in items if g == f).to_dict() for f in fams},
        }
    return out


def bench_compare(args) -> None:
    from remos_sim.eval.features import default_extractor_dir, load_extractor
    from remos_sim.eval.metrics import fid as fid_score
    from remos_sim.motion.convert import convert_bvh
    from remos_sim.nn.checkpoint import load_model
    from remos_sim.sampling import SampleConfig, fit_to_model, synthesize_clip

    torch.set_num_threads(args.threads)
    model, _ = load_model(args.checkpoint)
    sets = {}
    if args.data:
        from remos_sim.motion.dataset import list_split, spread

        paths = list(list_split(args.data, args.split))
        if args.families:
            picked = []
            for fam in args.families.split(","):
                hits = [q for q in paths if Path(q).name.startswith(fam + "_")]
                if not hits:
                    raise SystemExit(f"no clip of family {fam!r} in {args.data}/{args.split}")
                picked += spread(hits, args.per_family)
            paths = picked
        else:
            paths = spread(paths, args.clips)
        from remos_sim.motion.clip import load_pair

        args.clip_files = [str(q) for q in paths]
        sets["synthetic " + args.split] = [fit_to_model(load_pair(q), model) for q in paths]
    if args.cmu:
        d = Path(args.cmu)
        # The real CMU actor (18_01) with its partner (19_01): the partner is no ground truth of the
        # model's reaction (no MPJPE); the ground metrics use the actor's soles, as the guidance does.
        sets["CMU 18_01/19_01"] = [fit_to_model(convert_bvh(d / "18_01.bvh", d / "19_01.bvh"), model)]
    extractor = None
    try:
        extractor = load_extractor(args.features or default_extractor_dir())
    except Exception as e:  # noqa: BLE001 (FID is optional where no extractor ships)
        print(f"(no FID: {e})")
    from remos_sim.eval.features import clip_family
    from remos_sim.physics.plausibility import reference_contacts
    from remos_sim.sampling import touch_plan

    cfg = SampleConfig(steps=args.steps, samples=args.samples)
    modes = tuple(args.modes)
    results: dict = {}
    for set_name, clips in sets.items():
        synthetic = set_name.startswith("synthetic")
        plain_cols = tuple(f"{m}:plain" for m in modes) if args.plain_rows else ()
        cols = (("reference",) if synthetic else ()) + modes + plain_cols
        rows: dict = {m: [] for m in cols}
        fid: dict = {m: [] for m in cols}
        emb: dict = {m: [] for m in modes}
        emb_real = []
        for i, clip in enumerate(clips):
            ref = clip.reactor if synthetic else None
            soles_from = clip.reactor if synthetic else clip.actor
            # synthetic: the planned contacts; CMU: the contacts of the tracked partner
            planned = reference_contacts(clip, hands=args.track_hands)
            family = clip_family(clip) or set_name
            if synthetic:  # the tracked reference reactor: what the contacts score when the motion is right
                m, f = _metrics(clip.actor, clip.reactor, ref, clip.skeleton, clip.fps, soles_from, planned,
                                args.track_hands, touch_plan(clip, args.touch))
                rows["reference"].append({**m, "seconds": 0.0})
                fid["reference"].append((family, f))
            for mode in modes:
                terms, plan = _terms(mode, model, args, clip)
                t0 = time.perf_counter()
                samples = synthesize_clip(clip, model, cfg, guidance=terms, seed=args.seed)
                dt = time.perf_counter() - t0
                per = [_metrics(clip.actor, s, ref, clip.skeleton, clip.fps, soles_from, planned, args.track_hands,
                                plan) for s in samples]
                fid[mode] += [(family, f) for _, f in per]
                m = {k: _nanmean([p[k] for p, _ in per]) for k in per[0][0]}
                m["seconds"] = dt
                rows[mode].append(m)
                if extractor is not None and clip.skeleton.joint_names == extractor.skeleton.joint_names:
                    for s in samples:
                        emb[mode].append(extractor.embed(clip.actor, s, "body"))
                print(f"{set_name} clip {i}: {mode:>8} " + " ".join(f"{k}={v:.2f}" for k, v in m.items()),
                      flush=True)
                if args.plain_rows:  # the same samples tracked plainly: contact-aware retargeting's own share
                    per = [_metrics(clip.actor, s, ref, clip.skeleton, clip.fps, soles_from, planned,
                                    args.track_hands) for s in samples]
                    fid[mode + ":plain"] += [(family, f) for _, f in per]
                    rows[mode + ":plain"].append({**{k: _nanmean([p[k] for p, _ in per]) for k in per[0][0]},
                                                  "seconds": dt})
            if extractor is not None and ref is not None and clip.skeleton.joint_names == \
                    extractor.skeleton.joint_names:
                emb_real.append(extractor.embed(clip.actor, ref, "body"))
        agg = {m: {k: _nanmean([r[k] for r in rows[m]]) for k in rows[m][0]} for m in cols}
        if emb_real and len(np.concatenate(emb_real)) > 2:
            real = np.concatenate(emb_real)
            for m in modes:
                agg[m]["fid"] = fid_score(np.concatenate(emb[m]), real)
        results[set_name] = {"clips": len(clips), "samples": args.samples, "modes": agg,
                             "contact_fidelity": _fidelity_table(fid),
                             "per_clip": rows}  # each clip's metrics (means over its samples), for intervals
        if synthetic:
            results[set_name]["files"] = args.clip_files
    results["_checkpoint"] = _checkpoint_label(args.checkpoint)
    _write(results, args)


def _nanmean(values) -> float:
    x = np.asarray(values, np.float64)
    return float(x[~np.isnan(x)].mean()) if (~np.isnan(x)).any() else float("nan")


def _checkpoint_label(path: str) -> dict:
    """What checkpoint the results come from: its training step and weights, from the model's metadata."""
    from remos_sim.nn.checkpoint import read_config

    _, meta = read_config(Path(path))
    from remos_sim.resources import portable_paths

    return {"path": portable_paths(str(path)), "step": meta.get("step"), "weights": meta.get("weights", "last")}


def _write(results: dict, args) -> None:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ck = results.get("_checkpoint", {})
    lines = ["# Contact-feedback guidance: unguided vs spatial vs contact vs both", "",
             f"Command: `python bench/bench_contact_guidance.py compare {' '.join(sys.argv[2:])}`", "",
             f"Checkpoint: `{ck.get('path')}` (training step {ck.get('step', '?')}, weights: {ck.get('weights')}).", "",
             f"Sampler: DDIM {args.steps} steps, {args.samples} sample(s) per clip (metrics averaged over "
             f"samples, then clips), seed {args.seed}; contact guidance start_t={args.start_t}, "
             f"sim_at={tuple(args.sim_at)}, smooth={args.smooth}, weights {args.contact_weights or 'default'} "
             f"({', '.join(f'{k} {v}' for k, v in ContactGuidanceConfig().weights.items())}), fused windows "
             "(one simulation of the whole clip per sample and simulation step); spatial "
             f"gamma={args.gamma}. Ratio = mode / none. Ground metrics on the soles of the reference "
             "person (synthetic: the clip's reference reactor; CMU: the actor 18_01, whose soles "
             "the guidance uses too); tracked on the "
             f"{'humanoids with fingers' if args.track_hands else 'body humanoids'}, contact-aware on each row's "
             f"touch plan (the one its sampling used; rows sampled without one, and the reference, on the "
             f"--touch plan: {args.touch}); seconds = wall time of "
             "sampling one clip (all samples), not the metrics.", ""]
    for set_name, r in results.items():
        if set_name.startswith("_"):
            continue
        cols = list(r["modes"])
        base_mode = "none" if "none" in cols else cols[-1]
        others = [m for m in cols if m not in ("reference", base_mode)]
        keys = list(r["modes"][base_mode])
        header = "| " + " | ".join(["metric", *cols, *(f"{m}/{base_mode}" for m in others)]) + " |"
        lines += [f"## {set_name} ({r['clips']} clips)", "", header,
                  "|---" * (1 + len(cols) + len(others)) + "|"]
        for k in keys:
            base = r["modes"][base_mode][k]
            vals = [r["modes"][m].get(k, float("nan")) for m in cols]
            ratios = [(r["modes"][m].get(k, float("nan")) / base if base else float("nan")) for m in others]
            lines.append("| " + " | ".join([k, *(f"{v:.2f}" for v in vals + ratios)]) + " |")
        lines += ["", "Contact fidelity, pooled over clips and samples (recall: planned frames; precision: touch "
                  "frames; +-0.15 s; touch = MuJoCo contacts, near = within 1 cm or MuJoCo; kin. = the sampled "
                  "joints before tracking):", "",
                  "| row | touch recall | touch precision | near recall | near precision | kin. touch recall | "
                  "kin. near recall | planned frames |", "|---|---|---|---|---|---|---|---|"]

        def pct(v) -> str:
            return "-" if v is None else f"{100 * v:.0f} %"

        fams = sorted({f for row in r["contact_fidelity"].values() for f in row["by_family"]})
        for row, fr in r["contact_fidelity"].items():
            p, k = fr["pooled"], fr["pooled_kinematic"]
            lines.append(f"| {row} | {pct(p['recall_touch'])} | {pct(p['precision_touch'])} | "
                         f"{pct(p['recall_near'])} | {pct(p['precision_near'])} | {pct(k['recall_touch'])} | "
                         f"{pct(k['recall_near'])} | {p['planned_frames']} |")
        lines += ["", "Per family: touch recall / near recall / touch precision", "",
                  "| row | " + " | ".join(fams) + " |", "|---" * (1 + len(fams)) + "|"]
        for row, fr in r["contact_fidelity"].items():
            cells = [fr["by_family"].get(f) for f in fams]
            lines.append(f"| {row} | " + " | ".join(
                "-" if c is None else f"{pct(c['recall_touch'])} / {pct(c['recall_near'])} / "
                f"{pct(c['precision_touch'])}" for c in cells) + " |")
        lines.append("")
    text = "\n".join(lines)
    print(text)
    write_text_atomic(out / "contact_guidance.md", text + "\n", overwrite=True)
    write_text_atomic(out / "contact_guidance.json", json.dumps(results, indent=2) + "\n", overwrite=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="what", required=True)
    k = sub.add_parser("kernels")
    k.add_argument("--window", type=int, default=20)
    k.add_argument("--repeats", type=int, default=10)
    c = sub.add_parser("compare")
    c.add_argument("--checkpoint", default=str(REPO / "models" / "remos-synth"))
    c.add_argument("--data", default=None, help="synthetic data folder (with split folders)")
    c.add_argument("--split", default="test")
    c.add_argument("--clips", type=int, default=8)
    c.add_argument("--cmu", default=str(REPO.parent / "shared" / "data" / "cmu_pairs"))
    c.add_argument("--features", default=None)
    c.add_argument("--steps", type=int, default=25)
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--gamma", type=float, default=1e-3, help="spatial guidance scale")
    c.add_argument("--start-t", type=int, default=ContactGuidanceConfig().start_t)
    c.add_argument("--sim-at", type=int, nargs="*", default=list(ContactGuidanceConfig().sim_at))
    c.add_argument("--smooth", type=float, default=ContactGuidanceConfig().smooth)
    c.add_argument("--out", default=str(REPO / "bench" / "results"))
    c.add_argument("--families", default=None, help="comma list: --per-family test clips of each family")
    c.add_argument("--per-family", type=int, default=1, help="clips of each of --families, spread over them")
    c.add_argument("--samples", type=int, default=1)
    c.add_argument("--threads", type=int, default=1, help="torch threads")
    c.add_argument("--contact-weights", default=None, help="NAME=W,... (see ContactGuidanceConfig)")
    c.add_argument("--no-cmu", dest="cmu", action="store_const", const=None)
    c.add_argument("--modes", nargs="+", choices=MODES, default=list(MODES), help="guidance rows (default: all)")
    c.add_argument("--placement", choices=("predicted", "real", "none"), default="predicted",
                   help="placement guidance plan added to every row (default predicted, as remos-sim sample)")
    c.add_argument("--placement-gamma", type=float, default=PLACEMENT_GAMMA,
                   help=f"placement guidance scale (default {PLACEMENT_GAMMA:g})")
    c.add_argument("--touch", choices=("predicted", "planned", "none"), default="predicted",
                   help="the touch plan of contact seeking where a mode names none, and of the contact-aware "
                        "tracking of every row that samples without one (default: predicted; none: plain tracking)")
    c.add_argument("--plain-rows", action="store_true",
                   help="also track every row's samples plainly (rows MODE:plain), so that contact-aware "
                        "retargeting's own share is measured on the same samples")
    c.add_argument("--track-hands", action="store_true",
                   help="track on humanoids with fingers (a grasp needs them; default: the body humanoids)")
    args = p.parse_args()
    bench_kernels(args) if args.what == "kernels" else bench_compare(args)


if __name__ == "__main__":
    main()
