"""The generator's entry points: one clip from (family, seed), and a data set with splits.

Determinism: a clip depends only on (family, seed, config); its random stream is
``numpy.random.default_rng([seed, family index, attempt])``. Data-set splits draw seeds from
disjoint ranges (``SPLIT_SEEDS``), so no clip of the test set appears in training.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from remos_sim.errors import InputError, did_you_mean
from remos_sim.fileio import check_output, write_text_atomic
from remos_sim.motion.clip import PairClip, save_pair
from remos_sim.skeleton import SMPLH52
from remos_sim.synth.checks import contact_distance, penetration_outside_contacts
from remos_sim.synth.families import FAMILY_MODULES, family_module
from remos_sim.synth.families._common import new_ctx
from remos_sim.synth.scene import close_hands

FAMILIES: tuple[str, ...] = FAMILY_MODULES
SPLIT_SEEDS = {"train": (0, 1_000_000), "val": (1_000_000, 2_000_000), "test": (2_000_000, 3_000_000)}
SPLIT_FRACTIONS = {"train": 0.8, "val": 0.1, "test": 0.1}
_MAX_ATTEMPTS = 6
TOUCH = 0.02  # a hand this near [m] the part it plans to touch counts as touching it
_MAX_DEPTH = 0.008  # a draw whose persons overlap deeper than this [m] outside planned contacts is redrawn


@dataclasses.dataclass(frozen=True, kw_only=True)
class SynthConfig:
    """Settings of generated clips.

    Attributes:
      seconds: clip length [s].
      fps: frame rate [1/s].
      check_penetration: redraw a clip (from the next attempt of its seed) whose persons overlap
        deeper than 8 mm outside its planned contacts.
    """

    seconds: float = 4.0
    fps: float = 20.0
    check_penetration: bool = True

    def __post_init__(self) -> None:
        if not (np.isfinite(self.fps) and 5.0 <= self.fps <= 240.0):
            raise InputError(f"fps must be between 5 and 240, got {self.fps}")
        if not (np.isfinite(self.seconds) and 0.0 < self.seconds <= 120.0):
            raise InputError(f"seconds must be in (0, 120], got {self.seconds}")

    @property
    def n_frames(self) -> int:
        return int(round(self.seconds * self.fps))


def check_families(families: Sequence[str]) -> tuple[str, ...]:
    """`families` checked against :data:`FAMILIES` (the error lists the known ones)."""
    fams = tuple(families)
    if not fams:
        raise InputError(f"no families given; known: {', '.join(FAMILIES)}")
    bad = [f for f in fams if f not in FAMILIES]
    if bad:
        raise InputError(f"unknown famil{'y' if len(bad) == 1 else 'ies'} {bad}"
                         f"{did_you_mean(bad[0], FAMILIES)}; known: {', '.join(FAMILIES)}")
    return fams


def min_seconds(family: str) -> float:
    """The shortest clip [s] `family` can be generated for."""
    return float(family_module(check_families([family])[0]).MIN_SECONDS)


def generate_clip(family: str, seed: int, config: SynthConfig = SynthConfig()) -> PairClip:
    """One synthetic two-person clip on ``smplh52`` (actor, reactor, fingers), deterministic per seed.

    Raises:
      InputError: for an unknown family, a negative seed, or `config.seconds` too short for `family`.
    """
    check_families([family])
    mod = family_module(family)
    if config.seconds < mod.MIN_SECONDS:
        raise InputError(f"family {family!r} needs clips of at least {mod.MIN_SECONDS} s, got {config.seconds} s")
    if int(seed) != seed or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    fam_idx = FAMILIES.index(family)
    best = None
    for attempt in range(_MAX_ATTEMPTS):
        rng = np.random.default_rng([int(seed), fam_idx, attempt])
        ctx = new_ctx(rng, config.fps, config.n_frames)
        scene = mod.build(ctx)
        close_hands(scene)
        depth = 0.0
        if config.check_penetration:
            records = [c.record() for c in scene.contacts]
            depth = float(penetration_outside_contacts(scene.actor.joints, scene.reactor.joints, records).max())
        if best is None or depth < best[0]:
            best = (depth, attempt, ctx, scene)
        if depth <= _MAX_DEPTH:
            break
    depth, attempt, ctx, scene = best  # the draw that overlaps least where every draw overlaps
    actor, reactor = scene.actor.joints, scene.reactor.joints
    scene.contacts = [_snap(c, actor, reactor) for c in scene.contacts]
    meta = {
        "source": "synthetic",
        "family": family,
        "seed": int(seed),
        "attempt": attempt,
        "fps": config.fps,
        "contacts": [c.record() for c in scene.contacts],
        "params": {**ctx.params, family: scene.params},
        "max_penetration_outside_contacts_m": round(depth, 5),
    }
    clip = PairClip(
        actor=actor.astype(np.float32),
        reactor=reactor.astype(np.float32),
        skeleton=SMPLH52,
        fps=config.fps,
        body_only=False,
        meta=meta,
    )
    return clip.with_record("synth", family=family, seed=int(seed), seconds=config.seconds, fps=config.fps)


def _snap(c, actor: np.ndarray, reactor: np.ndarray):
    """The planned contact widened to the whole run of frames in which the hand is within
    :data:`TOUCH` of the part (the approach's last centimetres and the release's first)."""
    d = contact_distance(actor, reactor, c.record())
    start, end = c.start, c.end
    while start > 0 and d[start - 1] < TOUCH:
        start -= 1
    while end < len(d) and d[end] < TOUCH:
        end += 1
    return dataclasses.replace(c, start=start, end=end)


def split_plan(
    n_clips: int, families: Sequence[str], *, seed: int = 0, split: str = "all"
) -> list[tuple[str, str, int]]:
    """(split, family, clip seed) of each clip of a data set, families taken in turn.

    `split` "all" divides `n_clips` into train/val/test by :data:`SPLIT_FRACTIONS` (at least one
    each where n_clips >= 3); a single split name puts all clips there. Clip seeds are
    ``range_start + seed * 10_000 + index``, so data sets of different `seed` do not overlap
    (for fewer than 10,000 clips per split).
    """
    fams = check_families(families)
    if int(n_clips) != n_clips or n_clips < 1:
        raise InputError(f"the number of clips must be a positive integer, got {n_clips!r}")
    if seed < 0 or seed >= 100:
        raise InputError(f"a data set seed must be in [0, 100), got {seed}")
    if split == "all":
        n_val = max(1, int(round(n_clips * SPLIT_FRACTIONS["val"]))) if n_clips >= 3 else 0
        n_test = max(1, int(round(n_clips * SPLIT_FRACTIONS["test"]))) if n_clips >= 3 else 0
        counts = {"train": n_clips - n_val - n_test, "val": n_val, "test": n_test}
    elif split in SPLIT_SEEDS:
        counts = {split: n_clips}
    else:
        raise InputError(f"split must be one of train, val, test, all; got {split!r}")
    if max(counts.values()) > 10_000:
        raise InputError(f"at most 10,000 clips per split, got {max(counts.values())}")
    plan = []
    for name, n in counts.items():
        lo = SPLIT_SEEDS[name][0] + seed * 10_000
        plan.extend((name, fams[i % len(fams)], lo + i) for i in range(n))
    return plan


def clip_filename(family: str, seed: int) -> str:
    return f"{family}_{seed:07d}.npz"


def _make_one(job: tuple[str, int, SynthConfig, str, bool]) -> str:
    family, seed, config, path, overwrite = job
    save_pair(generate_clip(family, seed, config), path, overwrite=overwrite)
    return path


def generate_dataset(
    out_dir: str | os.PathLike,
    n_clips: int,
    *,
    config: SynthConfig = SynthConfig(),
    families: Sequence[str] = FAMILIES,
    seed: int = 0,
    split: str = "all",
    workers: int = 1,
    overwrite: bool = False,
    progress: Callable | None = None,
    record: dict | None = None,
) -> dict:
    """Writes `n_clips` clips into ``out_dir/{train,val,test}/<family>_<seed>.npz`` and ``dataset.json``.

    `workers` > 1 generates in that many processes (each clip still depends only on its seed).
    `progress` wraps the iterator of finished clips (a progress bar). Returns the ``dataset.json``
    content.

    Raises:
      InputError: bad counts, families, split, or seconds too short for a family.
      OutputExistsError: a clip file or dataset.json exists and `overwrite` is false (checked
        before anything is written).
    """
    fams = check_families(families)
    for f in fams:
        if config.seconds < min_seconds(f):
            raise InputError(f"family {f!r} needs clips of at least {min_seconds(f)} s, got {config.seconds} s")
    plan = split_plan(n_clips, fams, seed=seed, split=split)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out} exists and is not a folder")
    index_path = check_output(out / "dataset.json", overwrite=overwrite)
    jobs = [(f, s, config, str(out / sp / clip_filename(f, s)), overwrite) for sp, f, s in plan]
    for j in jobs:
        check_output(j[3], overwrite=overwrite)
    for sp in {p[0] for p in plan}:
        (out / sp).mkdir(parents=True, exist_ok=True)
    wrap = progress or (lambda it, total: it)
    if workers > 1 and len(jobs) > 1:
        import multiprocessing as mp

        with mp.get_context("fork" if os.name == "posix" else "spawn").Pool(workers) as pool:
            for _ in wrap(pool.imap_unordered(_make_one, jobs, chunksize=8), len(jobs)):
                pass
    else:
        for _ in wrap(map(_make_one, jobs), len(jobs)):
            pass
    counts: dict[str, dict[str, int]] = {}
    for sp, f, _ in plan:
        counts.setdefault(sp, {}).setdefault(f, 0)
        counts[sp][f] += 1
    index = {
        "source": "synthetic",
        "skeleton": SMPLH52.name,
        "body_only": False,
        "fps": config.fps,
        "seconds": config.seconds,
        "frames": config.n_frames,
        "families": list(fams),
        "clips": {sp: sum(c.values()) for sp, c in counts.items()},
        "clips_per_family": counts,
        "seed": seed,
        "seed_ranges": {
            sp: [SPLIT_SEEDS[sp][0] + seed * 10_000, SPLIT_SEEDS[sp][0] + seed * 10_000 + sum(c.values())]
            for sp, c in counts.items()
        },
        "split_seed_ranges": {k: list(v) for k, v in SPLIT_SEEDS.items()},
        "files": {sp: [clip_filename(f, s) for p, f, s in plan if p == sp] for sp in counts},
        **({"history": [record]} if record else {}),
    }
    write_text_atomic(index_path, json.dumps(index, indent=1), overwrite=overwrite)
    return index
