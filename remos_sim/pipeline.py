"""The whole pipeline of one scene: actor, sample, track, contact-guided resample, track, export, report.

Every stage writes its files into the run folder and is skipped when they are already there, so a run
that was stopped continues where it stopped. The folder's ``scene.json`` records the scene the files
belong to; a different scene in the same folder is refused rather than mixed in.

Run folder::

    scene.json            the scene, as run
    actor.npz             the actor clip (with the reference reactor where the source has one)
    unguided/sample.npz   reactions sampled with the scene's guidance (spatial by default)
    unguided/SIM.npz      ... tracked on MuJoCo humanoids, with STATS.json beside it
    guided/sample.npz     reactions resampled with contact feedback (guided.guidance)
    guided/SIM.npz        ... tracked again, with STATS.json
    scene.usda            the guided run (or the unguided one) for usdview / Blender / Omniverse
    preview.mp4, .png     offscreen preview and contact sheet
    report.md             every sample of both runs, guided against unguided (export/report.py)
    summary.json          headline figures per sample with mean and sd, flags, provenance, stage times
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from remos_sim.errors import InputError, RemosError, SkeletonError
from remos_sim.fileio import write_text_atomic
from remos_sim.motion.clip import PairClip, load_pair, save_pair
from remos_sim.nn.checkpoint import SHIPPED_CHECKPOINT
from remos_sim.scene import Scene, check_inputs


@dataclasses.dataclass(frozen=True)
class RunResult:
    """What a run wrote: the folder, each stage's status (``done`` or ``reused``), and the summary."""

    out_dir: Path
    stages: dict[str, str]
    summary: dict[str, Any]


def load_actor(scene: Scene) -> PairClip:
    """The scene's actor clip: a synthetic clip, a pair file, or a BVH file."""
    spec = scene.actor
    if spec.file:
        path = scene.resolve(spec.file)
        if path.suffix.lower() == ".bvh":
            from remos_sim.motion.convert import convert_bvh

            return convert_bvh(path, config=spec.convert_config())
        return load_pair(path)
    from remos_sim.synth import SynthConfig, generate_clip

    return generate_clip(spec.family, spec.seed, SynthConfig(seconds=spec.seconds, fps=spec.fps, setup=spec.setup))


def _sample(actor: PairClip, model, scene: Scene, *, guidance: str, steps: int, label: str) -> PairClip:
    from remos_sim.guidance import guidance_terms
    from remos_sim.sampling import SampleConfig, check_clip, placement_plan, synthesize_clip, touch_plan

    check_clip(actor, model)
    s = scene.sample
    config = SampleConfig(sampler=s.sampler, steps=steps, samples=s.samples)
    plan = touch_plan(actor, s.touch) if guidance in ("contact", "all") else None
    placement = placement_plan(actor, s.placement)
    terms = guidance_terms(guidance, mask_threshold=model.config.mask_threshold, gamma=s.gamma, plan=plan,
                           placement=placement)
    samples = synthesize_clip(actor, model, config, guidance=terms, seed=s.seed)
    extras = dict(actor.extras)
    if actor.reactor is not None:
        extras["reactor_reference"] = actor.reactor.astype(np.float32)
    from remos_sim.nn.checkpoint import resolve
    from remos_sim.provenance import checkpoint_digest, package_versions

    ckpt = resolve(scene.resolve(s.checkpoint) if s.checkpoint else SHIPPED_CHECKPOINT)
    return actor.replace(reactor=samples[0], reactor_samples=samples, extras=extras).with_record(
        "sample", stage=label, checkpoint=str(ckpt), checkpoint_sha256=checkpoint_digest(ckpt), seed=s.seed,
        sampler=s.sampler, steps=steps, samples=s.samples, guidance=guidance, gamma=s.gamma,
        touch=s.touch if plan is not None else "none", touch_pairs=list(plan.pairs) if plan is not None else [],
        placement=s.placement if placement is not None else "none", versions=package_versions())


def _track(clip: PairClip, scene: Scene, sim_path: Path, stats_path: Path) -> dict:
    from remos_sim.physics.simfile import track_to_sim
    from remos_sim.physics.tracker import TrackConfig
    from remos_sim.sampling import touch_plan

    # Contact-aware retargeting with the touch plan the sampling used (the actor's, predicted): a hand the
    # reaction leaves a few centimetres short is closed onto the partner in MuJoCo.
    plan = touch_plan(clip, scene.sample.touch)
    out, stats = track_to_sim(clip, TrackConfig(residual=scene.track.residual), samples=True, touch=plan,
                              record={"residual": scene.track.residual, "stage": sim_path.parent.name,
                                      "touch": scene.sample.touch if plan is not None else "none"})
    save_pair(out, sim_path, overwrite=True)
    write_text_atomic(stats_path, json.dumps(stats, indent=2), overwrite=True)
    return stats


def run_summary_json(out: Path) -> dict[str, Any]:
    """summary.json's runs: each run over all its samples (per-sample values, mean and sd of the headline
    metrics, flags, provenance) and the difference of the means, guided - unguided."""
    from remos_sim.export.report import summarize_runs
    from remos_sim.export.summary import compare

    summaries = summarize_runs(out)
    res: dict[str, Any] = {"runs": {k: s.as_json() for k, s in summaries.items()}}
    if {"unguided", "guided"} <= set(summaries):
        diff, notes = compare(summaries["unguided"], summaries["guided"])
        res["guided_minus_unguided"] = diff
        res["notes"] = notes
    return res


def run_scene(scene: Scene, out_dir: str | os.PathLike, *, overwrite: bool = False,
              log: Callable[[str], None] = print) -> RunResult:
    """Runs every stage of `scene` into `out_dir`, reusing the stages whose files are there.

    Raises:
      InputError: if `out_dir` holds a run of a different scene (unless `overwrite`), or a file the scene
        names is missing (an unset `${NAME}` variable included).
    """
    check_inputs(scene)  # before anything is written: a missing input leaves no run folder behind
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    record = dataclasses.asdict(scene)
    record.pop("source")
    scene_file = out / "scene.json"
    if scene_file.exists() and not overwrite and json.loads(scene_file.read_text()) != record:
        raise InputError(f"{out} holds a run of a different scene; use another folder or --overwrite")
    write_text_atomic(scene_file, json.dumps(record, indent=2), overwrite=True)

    stages: dict[str, str] = {}
    timing: dict[str, float] = {}
    cache: dict[str, Any] = {}

    def stage(name: str, outputs: list[Path], fn: Callable[[], None]) -> None:
        if not overwrite and all(p.exists() for p in outputs):
            stages[name] = "reused"
            log(f"[{len(stages)}] {name}: reused {', '.join(p.name for p in outputs)}")
            return
        t0 = time.perf_counter()
        for p in outputs:
            p.parent.mkdir(parents=True, exist_ok=True)
        fn()
        timing[name] = time.perf_counter() - t0
        stages[name] = "done"
        log(f"[{len(stages)}] {name}: {timing[name]:.1f} s -> {', '.join(str(p.relative_to(out)) for p in outputs)}")

    def model():
        if "model" not in cache:
            from remos_sim.nn.checkpoint import load_model

            ckpt = scene.resolve(scene.sample.checkpoint) if scene.sample.checkpoint else SHIPPED_CHECKPOINT
            cache["model"] = load_model(ckpt)[0]
        return cache["model"]

    actor_path = out / "actor.npz"
    stage("actor", [actor_path], lambda: save_pair(load_actor(scene).with_record("run", scene=scene.name),
                                                   actor_path, overwrite=True))

    def sample_into(path: Path, guidance: str, steps: int, label: str) -> None:
        from remos_sim.sampling import fit_to_model

        actor = fit_to_model(load_pair(actor_path), model())
        try:
            sample = _sample(actor, model(), scene, guidance=guidance, steps=steps, label=label)
        except SkeletonError as e:
            if scene.actor.skeleton != "source":
                raise
            raise SkeletonError(f"{e}: actor.skeleton = 'source' keeps the BVH's own joints, which needs a "
                                "checkpoint trained on them (sample.checkpoint)") from None
        save_pair(sample, path, overwrite=True)

    runs = [("unguided", scene.sample.guidance, scene.sample.steps)]
    if scene.guided.enabled:
        runs.append(("guided", scene.guided.guidance, scene.guided.steps))
    for label, guidance, steps in runs:
        d = out / label
        stage(f"sample ({label}: {guidance})", [d / "sample.npz"],
              lambda d=d, g=guidance, s=steps, lb=label: sample_into(d / "sample.npz", g, s, lb))
        stage(f"track ({label})", [d / "SIM.npz", d / "STATS.json"],
              lambda d=d: _track(load_pair(d / "sample.npz"), scene, d / "SIM.npz", d / "STATS.json"))

    final = out / runs[-1][0]
    usd_path = out / f"scene.{scene.export.usd}"

    def export() -> None:
        from remos_sim.export.simdata import load_sim
        from remos_sim.export.usd import export_usd
        from remos_sim.motion.clip import provenance

        export_usd(load_sim(final / "SIM.npz", stats=final / "STATS.json"), usd_path, overwrite=True,
                   record=provenance("run", scene=record))

    stage("export", [usd_path], export)

    if scene.export.render:
        def render() -> None:
            os.environ.setdefault("MUJOCO_GL", "egl")
            from remos_sim.export.render import render_preview
            from remos_sim.export.simdata import load_sim

            sim = load_sim(final / "SIM.npz")
            render_preview(sim, out / "preview.mp4", sheet=out / "preview.png", overwrite=True,
                           title=f"{scene.name}: the {final.name} run, sample 0 of {scene.sample.samples} "
                                 f"({sim.num_frames} frames at {sim.fps:g} fps)")

        try:
            stage("render", [out / "preview.mp4", out / "preview.png"], render)
        except RemosError as e:  # no EGL here: the rest of the run still stands
            stages["render"] = f"skipped: {e}"
            log(f"[{len(stages)}] render: skipped ({e})")

    if scene.export.report:
        def report() -> None:
            import matplotlib

            matplotlib.use("Agg")
            from remos_sim.export.report import write_report

            write_report(out, output=out / "report.md", overwrite=True)

        stage("report", [out / "report.md"], report)

    summary = {"scene": scene.name, **run_summary_json(out)}
    summary.update({
        "stages": stages,
        "seconds": timing,
        "files": sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()),
    })
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2), overwrite=True)
    log(f"wrote {out / 'summary.json'}")
    return RunResult(out_dir=out, stages=stages, summary=summary)
