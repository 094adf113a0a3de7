"""Do the hands meet on the real actor? The CMU handshake (18_01 / 19_01), each person as the actor in turn,
its reaction sampled and tracked in MuJoCo as ``remos-sim sample`` then ``remos-sim track`` do.

    python bench/bench_real_contact.py                                  # the shipped model, 3 samples
    python bench/bench_real_contact.py --samples 5 --guidance none all --out bench/results/real_contact

For each direction (A: subject 18 acts, B: subject 19 acts) and sampling seed 0 .. ``--samples`` - 1: the
actor brought onto the model's skeleton (``sampling.fit_to_model``: fingers from the arms), the touch plan
the touch predictor calls for it, the reaction sampled with the defaults of ``remos-sim sample`` (DDIM 20
steps, ``--guidance``: all, contact seeking on that plan), then both persons tracked with contact-aware
retargeting onto the same plan (the default of ``remos-sim track`` for such a reaction). The capture shakes
right hands over the meeting (the frames whose real root gap is within 0.1 m of its minimum,
:func:`remos_sim.eval.real_actor.meeting_frames`); per sample:

- right hands meet: the share of meeting frames in which a right-hand capsule (palm or finger) of the
  reactor is in MuJoCo contact, with normal force, with one of the actor's right hand
  (:func:`remos_sim.physics.fidelity.planned_frames_found`); within 1 cm or in contact: "near";
- kinematic gap: the median over the meeting of the smallest surface distance between the two right
  hands' capsules in the sampled motion, before any simulation [mm] (<= 0: they overlap);
- other touches: frames with MuJoCo contact between the persons that is not hand on hand (a hand on a hip,
  a body passing through the other);
- the plan: the pairs the predictor called for, and whether they include the right hands.

The real pair itself is tracked the same way (the reference row; its fingers too come from its arms). Each
cell: the mean over the samples [95 % bootstrap interval over them]. Prints a Markdown table and writes
``--out PREFIX`` .md and .json.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from _report import add_report_arguments, check_report, checkpoint_dir, command_line, write_report  # noqa: E402
from bench_real_actor import WHO, default_cmu_dir, load_cmu  # noqa: E402

from remos_sim.errors import RemosError  # noqa: E402

GUIDANCE = ("none", "spatial", "all")
HANDSHAKE = ("reactor:right_hand", "actor:right_hand")  # what the capture does over the meeting
METRICS = ("meet_touch", "meet_near", "kin_gap_mm", "other_frames", "plan_right")


def right_hand_gap_mm(actor_w: np.ndarray, reactor_w: np.ndarray, skeleton) -> np.ndarray:
    """(N,) the smallest surface distance [mm] between the right-hand capsules (palm, fingers) of two persons
    (N, J, 3) [m] (<= 0: overlap)."""
    from remos_sim.capsules import body_capsules

    caps = body_capsules(skeleton)
    idx = np.asarray([i for i, n in enumerate(caps.names)
                      if n.startswith("right_") and caps.part[i] in ("hand", "finger")])
    d = caps.surface_distance(actor_w, reactor_w, idx, idx)
    return 1000.0 * d.reshape(len(d), -1).min(axis=1)


def measure(pair, plan, meet: np.ndarray) -> dict:
    """Tracks `pair` (actor, reactor) with contact-aware retargeting onto `plan`; the metrics of one sample."""
    from remos_sim.physics.fidelity import PlannedContact, Touches, part_capsules, planned_frames_found
    from remos_sim.physics.tracker import TrackConfig, track

    res = track(pair, TrackConfig(), touch=plan)
    frames = np.flatnonzero(meet)
    want = [PlannedContact(hand=HANDSHAKE[0], other=HANDSHAKE[1], start=int(frames[0]), end=int(frames[-1]) + 1)]
    n, near, touch = planned_frames_found(res.contacts, want, pair.skeleton)
    t = Touches.from_record(res.contacts)
    person = ~t.near & (np.asarray(res.contacts.force) > 0) & ~np.isin(t.part2, ["ground"]) \
        & ~np.isin(t.part1, ["ground"])
    hand = sorted(f"{who}:{n}" for who in ("actor", "reactor") for side in ("left", "right")
                  for n in part_capsules(f"{side}_hand", pair.skeleton))
    hands = np.isin(t.part1, hand) & np.isin(t.part2, hand)
    other = set(t.frame[person & ~hands].tolist())
    gap = right_hand_gap_mm(pair.actor, pair.reactor, pair.skeleton)
    return {"meet_touch": touch / n, "meet_near": near / n, "kin_gap_mm": float(np.median(gap[meet])),
            "other_frames": float(len(other)),
            "plan_right": float(plan is not None and "|".join(HANDSHAKE) in plan.pairs),
            "pairs": [] if plan is None else list(plan.pairs), "fell": int(np.any(np.asarray(res.fall_frame) >= 0)),
            "unstable": int(res.unstable_frame >= 0)}


def run(clip, checkpoint: str, *, label: str, guidance: list[str], samples: int, steps: int,
        quiet: bool = False) -> dict:
    """{settings, results: {row: {directions: {d: {samples, summary}}, pooled, falls, unstable}}}; `label`: the
    checkpoint as the tables name it."""
    from remos_sim.eval.metrics import bootstrap_mean
    from remos_sim.eval.real_actor import meeting_frames
    from remos_sim.guidance import guidance_terms
    from remos_sim.motion.augment import swap_roles
    from remos_sim.nn.checkpoint import load_model
    from remos_sim.sampling import SampleConfig, fit_to_model, synthesize_clip, touch_plan

    model, _ = load_model(checkpoint)
    rows: dict[str, dict[str, list[dict]]] = {"real pair (the capture, tracked)": {}}
    rows.update({f"`{label}`, guidance `{g}`": {} for g in guidance})
    for d in WHO:
        pair = fit_to_model(swap_roles(clip) if d == "B" else clip, model)
        meet = meeting_frames(pair.actor, pair.reactor)
        plan = touch_plan(pair, "predicted")
        rows["real pair (the capture, tracked)"][d] = [measure(pair, plan, meet)]
        for g in guidance:
            terms = guidance_terms(g, mask_threshold=model.config.mask_threshold, gamma=1e-3, plan=plan)
            out = rows[f"`{label}`, guidance `{g}`"].setdefault(d, [])
            for seed in range(samples):
                reactor = synthesize_clip(pair.replace(reactor=None), model, SampleConfig(steps=steps),
                                          guidance=terms, seed=seed)[0]
                out.append(measure(pair.replace(reactor=reactor), plan, meet))
                if not quiet:
                    m = out[-1]
                    print(f"{g} {d} seed {seed}: right hands meet {m['meet_touch']:.2f} (near {m['meet_near']:.2f}), "
                          f"gap {m['kin_gap_mm']:.0f} mm, other {m['other_frames']:.0f}, plan {m['pairs']}",
                          file=sys.stderr)

    def summary(ms: list[dict]) -> dict:
        return {k: dict(zip(("mean", "low", "high"), bootstrap_mean(np.asarray([m[k] for m in ms], float)),
                            strict=True)) | {"n": len(ms)} for k in METRICS}

    results = {}
    for label, by_dir in rows.items():
        pooled = [m for ms in by_dir.values() for m in ms]
        results[label] = {"directions": {d: {"samples": ms, "summary": summary(ms)} for d, ms in by_dir.items()},
                          "pooled": summary(pooled), "falls": sum(m["fell"] for m in pooled),
                          "unstable": sum(m["unstable"] for m in pooled)}
    settings = {"checkpoint": label, "samples": samples, "steps": steps, "sampler": "ddim", "touch": "predicted",
                "meeting_margin_m": 0.1, "fps": clip.fps, "frames": clip.num_frames}
    return {"settings": settings, "results": results}


def _cell(s: dict, fmt: str) -> str:
    return f"{s['mean']:{fmt}} [{s['low']:{fmt}}, {s['high']:{fmt}}]"


def markdown(result: dict, command: str) -> str:
    st = result["settings"]
    lines = ["# Do the hands meet? The CMU handshake in MuJoCo", "", f"`{command}`", "",
             f"{st['frames']} frames at {st['fps']:g} fps; {st['samples']} samples per direction (seeds 0 .. "
             f"{st['samples'] - 1}), DDIM {st['steps']} steps; the touch plan: the predictor's on the actor, for "
             "the sampling's contact seeking and the tracker's contact-aware retargeting alike. Meeting: the real "
             "root gap within 0.1 m of its minimum (the capture shakes right hands there). Definitions: the "
             "bench's docstring.", "",
             "| run | direction | n | right hands in MuJoCo contact [share of meeting] | within 1 cm or in contact "
             "| kinematic right-hand gap [mm] | frames of other person contact | plan calls the right hands "
             "| falls |", "|---|---|---|---|---|---|---|---|---|"]
    for label, r in result["results"].items():
        for d, v in [*r["directions"].items(), ("pooled", {"summary": r["pooled"]})]:
            s = v["summary"]
            falls = r["falls"] if d == "pooled" else sum(m["fell"] for m in v["samples"])
            lines.append(f"| {label} | {WHO.get(d, d)} | {s['meet_touch']['n']} | {_cell(s['meet_touch'], '.2f')} | "
                         f"{_cell(s['meet_near'], '.2f')} | {_cell(s['kin_gap_mm'], '.0f')} | "
                         f"{_cell(s['other_frames'], '.1f')} | {_cell(s['plan_right'], '.2f')} | {falls} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=str(Path("models") / "remos-synth"), metavar="DIR",
                    help="model directory (default models/remos-synth)")
    ap.add_argument("--cmu-dir", type=Path, default=None,
                    help="folder of 18_01.bvh and 19_01.bvh (default $REMOS_CMU_DIR, else ../shared/data/cmu_pairs)")
    ap.add_argument("--samples", type=int, default=3, help="sampling seeds per direction (default 3)")
    ap.add_argument("--guidance", choices=GUIDANCE, nargs="+", default=["all"],
                    help="as remos-sim sample; several: a row each (default all)")
    ap.add_argument("--steps", type=int, default=20, help="DDIM steps (default 20, as remos-sim sample)")
    add_report_arguments(ap, "bench/results/real_contact")
    args = ap.parse_args(argv)
    try:
        if args.steps < 1 or args.samples < 1:
            raise RemosError(f"--steps and --samples must be >= 1, got {args.steps} and {args.samples}")
        check_report(args.out, overwrite=args.overwrite)
        where = checkpoint_dir(args.checkpoint)
        clip = load_cmu(args.cmu_dir or default_cmu_dir())
        result = run(clip, str(where), label=args.checkpoint, guidance=args.guidance, samples=args.samples,
                     steps=args.steps, quiet=args.quiet)
    except RemosError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    write_report(args.out, result, markdown(result, command_line("bench_real_contact.py", argv)),
                 overwrite=args.overwrite, quiet=args.quiet)
    return 0


if __name__ == "__main__":
    sys.exit(main())
