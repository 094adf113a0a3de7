"""Fan-out of tracking and evaluation over many clips with Ray: one task per item, results in input order.

A local Ray instance is started where no address is given (bounded: ``num_cpus``, no dashboard);
``address="auto"`` or ``"ray://HOST:10001"`` joins a running cluster (``ray start --head``). Every task
runs the same library function as the serial path, and :func:`map_items` gathers the results by
index, so the output equals the serial output whatever order the tasks finish in.

A task that raises a :class:`~remos_sim.errors.RemosError` (bad input) re-raises it here unchanged,
so the command line still prints one ``error:`` line and exits with code 2.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from remos_sim.errors import InputError, RemosError


@dataclasses.dataclass(frozen=True, kw_only=True)
class RayConfig:
    """Where and how wide the tasks run.

    Attributes:
      address: a running cluster (``auto``, ``HOST:6379``, ``ray://HOST:10001``); None: a local instance.
      num_cpus: CPUs of a local instance (None: Ray's default, all of this machine).
      cpus_per_task: CPUs reserved per task (tracking is single-threaded Python + MuJoCo: 1).
      gpus_per_task: GPUs reserved per task (e.g. 1 for the mjwarp backend on a GPU cluster).
      shutdown: stop a local instance this module started when the fan-out ends.
    """

    address: str | None = None
    num_cpus: int | None = None
    cpus_per_task: float = 1.0
    gpus_per_task: float = 0.0
    shutdown: bool = True

    def __post_init__(self) -> None:
        if self.num_cpus is not None and self.num_cpus < 1:
            raise InputError(f"num_cpus must be at least 1, got {self.num_cpus}")
        if self.cpus_per_task <= 0 or self.gpus_per_task < 0:
            raise InputError("cpus_per_task must be positive and gpus_per_task non-negative")


def _ray():
    try:
        import ray
    except ImportError as e:
        raise InputError(f"--ray needs the package ray (pip install 'remos-sim[scale]'); import failed: {e}") from None
    return ray


def ensure_ray(config: RayConfig) -> bool:
    """Connects to (or starts) Ray; returns True where this call started it (so the caller stops it)."""
    ray = _ray()
    if ray.is_initialized():
        return False
    kw: dict[str, Any] = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        if config.address is None:
            ray.init(num_cpus=config.num_cpus, **kw)
        else:
            ray.init(address=config.address, **kw)
    except ConnectionError as e:
        raise InputError(f"cannot reach a Ray cluster at {config.address!r}: {e}") from None
    return True


def _call(fn: Callable, item: Any) -> tuple[bool, Any]:
    """Runs in the task: (True, result) or (False, a RemosError) so bad input crosses intact."""
    try:
        return True, fn(item)
    except RemosError as e:
        return False, e


def map_items(fn: Callable[[Any], Any], items: Iterable[Any], *, config: RayConfig | None = None) -> list:
    """``[fn(x) for x in items]`` as Ray tasks; results in the order of `items`.

    `fn` and the items must be picklable (module-level functions, dataclasses, paths, arrays).
    """
    config = config or RayConfig()
    items = list(items)
    if not items:
        return []
    ray = _ray()
    started = ensure_ray(config)
    try:
        task = ray.remote(num_cpus=config.cpus_per_task, num_gpus=config.gpus_per_task)(_call)
        fn_ref = ray.put(fn)
        refs = [task.remote(fn_ref, x) for x in items]
        out = []
        for ok, value in ray.get(refs):
            if not ok:
                raise value
            out.append(value)
        return out
    finally:
        if started and config.shutdown:
            ray.shutdown()


# --- tracking: a folder of pair files in, one SIM file (and STATS.json) per input out ---------------------


@dataclasses.dataclass(frozen=True)
class TrackJob:
    """One file of a folder run: input pair file, SIM.npz and STATS.json to write."""

    input: Path
    output: Path
    stats: Path | None


def track_jobs(in_dir: str | Path, out_dir: str | Path, *, stats: bool = True,
               overwrite: bool = False) -> list[TrackJob]:
    """The jobs of ``track DIR -o OUT_DIR``: every ``*.npz`` of `in_dir` (sorted) -> ``OUT_DIR/<name>/SIM.npz``
    (+ ``OUT_DIR/<name>/STATS.json``: the one stats file name, and a folder ``remos-sim report`` reads as one
    run per clip). All outputs are checked before any work starts.

    Raises:
      InputError: `in_dir` is no folder or holds no ``.npz``; OutputExistsError: an output exists.
    """
    from remos_sim.fileio import check_output

    src = Path(in_dir)
    if not src.is_dir():
        raise InputError(f"{src}: expected a folder of pair files (.npz), found no such folder")
    files = sorted(p for p in src.iterdir() if p.suffix == ".npz" and p.is_file())
    if not files:
        raise InputError(f"{src}: expected pair files (.npz) in the folder, found none")
    dst = Path(out_dir)
    if dst.resolve() == src.resolve():
        raise InputError(f"the output folder must differ from the input folder {src}")
    jobs = [TrackJob(f, dst / f.stem / "SIM.npz", dst / f.stem / "STATS.json" if stats else None) for f in files]
    for j in jobs:
        check_output(j.output, overwrite=overwrite)
        if j.stats is not None:
            check_output(j.stats, overwrite=overwrite)
    return jobs


def track_file(job: TrackJob, config=None, *, overwrite: bool = False, record: dict | None = None) -> dict:
    """Tracks one pair file with the C tracker and writes its SIM.npz (and STATS.json), as ``remos-sim
    track`` does; returns the stats. Used by both the serial and the Ray path."""
    from remos_sim.motion.clip import load_pair
    from remos_sim.physics.tracker import track

    clip = load_pair(job.input)
    result = track(clip, config)
    return _write_result(clip, result, job, overwrite=overwrite, record=record, backend="mujoco")


def _write_result(clip, result, job: TrackJob, *, overwrite: bool, record: dict | None, backend: str) -> dict:
    from remos_sim.fileio import write_text_atomic
    from remos_sim.motion.clip import save_pair
    from remos_sim.physics.simfile import sim_clip

    out, stats = sim_clip(clip, result, record={**(record or {}), "input": str(job.input), "backend": backend})
    stats.pop("timing", None)  # wall time differs run to run; the file content should not
    job.output.parent.mkdir(parents=True, exist_ok=True)
    save_pair(out, job.output, overwrite=overwrite)
    if job.stats is not None:
        write_text_atomic(job.stats, json.dumps(stats, indent=2), overwrite=overwrite)
    return stats


def _track_task(args: tuple) -> dict:
    job, config, overwrite, record = args
    return track_file(job, config, overwrite=overwrite, record=record)


def track_folder(jobs: Sequence[TrackJob], config=None, *, ray: RayConfig | None = None, overwrite: bool = False,
                 record: dict | None = None) -> list[dict]:
    """Tracks every job (serially where `ray` is None, else one Ray task per file); returns the stats."""
    items = [(j, config, overwrite, record) for j in jobs]
    if ray is None:
        return [_track_task(x) for x in items]
    return map_items(_track_task, items, config=ray)


def track_folder_mjwarp(jobs: Sequence[TrackJob], config=None, *, backend=None, overwrite: bool = False,
                        record: dict | None = None) -> list[dict]:
    """Tracks every job as one MuJoCo Warp batch (clips as worlds) and writes the same files."""
    from remos_sim.motion.clip import load_pair
    from remos_sim.physics.mjwarp_backend import track_clips_mjwarp

    clips = [load_pair(j.input) for j in jobs]
    results = track_clips_mjwarp(clips, config, backend=backend)
    return [_write_result(c, r, j, overwrite=overwrite, record=record, backend="mjwarp")
            for c, r, j in zip(clips, results, strict=True)]


# --- evaluation: per-clip metrics, gathered independent of order ------------------------------------------


def clip_metrics(item: str | Path | tuple) -> dict:
    """Metrics of one clip (SPEC names).

    `item` is a pair file, or (generated pair file, reference pair file): the kinematic plausibility
    of every person of the (generated) file, and with a reference, MPJPE / MPJVE [mm] of the generated
    reactor against the reference reactor (over all ``reactor_samples`` where present: their mean, and
    the best sample's MPJPE).
    """
    from remos_sim.eval.metrics import mpjpe, mpjve
    from remos_sim.motion.clip import load_pair
    from remos_sim.physics.plausibility import motion_report

    gen_path, ref_path = (item if isinstance(item, tuple) else (item, None))
    clip = load_pair(gen_path)
    persons = [clip.actor] + ([clip.reactor] if clip.reactor is not None else [])
    out: dict[str, Any] = {"frames": int(clip.actor.shape[0]), "plausibility": motion_report(persons, clip.skeleton)}
    if ref_path is not None:
        ref = load_pair(ref_path)
        if ref.reactor is None:
            raise InputError(f"{ref_path}: the reference file has no reactor to compare with")
        samples = clip.reactor_samples if clip.reactor_samples is not None else clip.reactor[None]
        if samples is None or samples.shape[1:] != ref.reactor.shape:
            raise InputError(f"{gen_path}: expected reactor(s) of shape {ref.reactor.shape} like {ref_path}, "
                             f"found {None if samples is None else samples.shape[1:]}")
        per = [mpjpe(s, ref.reactor) for s in samples]
        out["mpjpe_mm"] = float(np.mean(per))
        out["mpjpe_best_mm"] = float(np.min(per))
        out["mpjve_mm"] = float(np.mean([mpjve(s, ref.reactor) for s in samples]))
    return out


def _mean_tree(trees: Sequence[dict]) -> dict:
    """The mean over clips of every number in the per-clip dicts (same keys), as nested dicts."""
    out: dict[str, Any] = {}
    for k in sorted(trees[0]):
        vals = [t[k] for t in trees if k in t]
        if isinstance(vals[0], dict):
            out[k] = _mean_tree(vals)
        elif isinstance(vals[0], int | float | np.floating | np.integer) and not isinstance(vals[0], bool):
            out[k] = float(np.mean(np.asarray(vals, dtype=np.float64)))
    return out


def gather_metrics(per_clip: dict[str, dict]) -> dict:
    """``{"clips": per clip by name (sorted), "mean": mean over clips}``; independent of the order the
    per-clip results arrived in (sorted by name, means in float64 over the sorted list)."""
    names = sorted(per_clip)
    if not names:
        raise InputError("no clips to evaluate")
    return {"num_clips": len(names), "clips": {n: per_clip[n] for n in names},
            "mean": _mean_tree([per_clip[n] for n in names])}


def evaluate_files(items: Sequence, *, metric_fn: Callable[[Any], dict] = clip_metrics,
                   ray: RayConfig | None = None) -> dict:
    """Per-clip metrics of every item (a pair file, or (generated, reference) files; see
    :func:`clip_metrics`), serially or one Ray task per item, and their gather (named by file stem)."""
    paths = [tuple(Path(p) for p in x) if isinstance(x, tuple | list) else Path(x) for x in items]
    names = [(p[0] if isinstance(p, tuple) else p).stem for p in paths]
    if len(set(names)) != len(names):
        raise InputError("the files to evaluate must have distinct names")
    if ray is None:
        res = [metric_fn(p) for p in paths]
    else:
        res = map_items(metric_fn, paths, config=ray)
    return gather_metrics(dict(zip(names, res, strict=True)))


# --- sampling for evaluation: one Ray task per clip ---------------------------------------------------------


def _sample_task(args: tuple) -> np.ndarray:
    from remos_sim.eval.evaluate import model_samples

    model, clip, cfg, i = args
    # clip i's seed, as serially
    (samples,), _ = model_samples(model, [clip], dataclasses.replace(cfg, seed=cfg.seed + i))
    return samples


def model_samples_ray(model, clips: Sequence, cfg, *, callback: Callable[[int, int], None] | None = None,
                      config: RayConfig | None = None) -> tuple[list[np.ndarray], float]:
    """:func:`remos_sim.eval.evaluate.model_samples` with each clip sampled in its own Ray task (clip i with
    seed ``cfg.seed + i``, as serially); returns the (S, N, J, 3) samples in clip order and the wall time
    per clip [s]. Equal to the serial samples where both use the same number of torch threads (Ray runs
    one-CPU tasks with one thread), else up to float rounding."""
    import time

    t0 = time.perf_counter()
    out = map_items(_sample_task, [(model, c, cfg, i) for i, c in enumerate(clips)], config=config)
    if callback is not None:
        callback(len(clips), len(clips))
    return out, (time.perf_counter() - t0) / max(1, len(clips))


# --- the command-line hooks (called from cli/track.py and cli/eval.py; no argparse objects here) -----------


def track_folder_command(in_dir: str | Path, out_dir: str | Path, *, config=None, use_ray: bool = False,
                         address: str | None = None, backend: str = "mujoco", device: str | None = None,
                         stats: bool = True, overwrite: bool = False, quiet: bool = False,
                         record: dict | None = None) -> int:
    """``remos-sim track DIR -o OUT_DIR [--ray [--address A]] [--backend mjwarp]``: one SIM.npz and
    STATS.json per pair file of DIR. Returns the exit code."""
    from remos_sim.motion.clip import load_pair

    jobs = track_jobs(in_dir, out_dir, stats=stats, overwrite=overwrite)
    if backend not in ("mujoco", "mjwarp"):
        raise InputError(f"--backend must be mujoco or mjwarp, got {backend!r}")
    for j in jobs:  # a broken input stops the run before any output is written
        load_pair(j.input)
    if backend == "mjwarp":
        if use_ray:
            raise InputError("--backend mjwarp batches the clips on one device; it does not combine with --ray")
        from remos_sim.physics.mjwarp_backend import MjwarpConfig

        res = track_folder_mjwarp(jobs, config, backend=MjwarpConfig(device=device), overwrite=overwrite,
                                  record=record)
    elif backend == "mujoco":
        res = track_folder(jobs, config, ray=RayConfig(address=address) if use_ray else None,
                           overwrite=overwrite, record=record)
    else:
        raise InputError(f"--backend must be mujoco or mjwarp, got {backend!r}")
    if not quiet:
        for j, s in zip(jobs, res, strict=True):
            t = s["tracking"]
            err = ", ".join(f"{who} {v['tracking_error_mm']['mean']:.1f} mm" for who, v in t.items())
            print(f"wrote {j.output}: tracking error {err}; stable {s['stability']['stable']}")
    return 0
