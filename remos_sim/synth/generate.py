"""The generator's entry points: one clip from (family, seed), and a data set with splits.

Determinism: a clip depends only on (family, seed, config); its random stream is
``numpy.random.default_rng([seed, family index, attempt])`` (a chained scene's index is 100 + its
place in :data:`~remos_sim.synth.chain.CHAINS`). Data-set splits draw seeds from
disjoint ranges (``SPLIT_SEEDS``), so no clip of the test set appears in training.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from remos_sim.capsules import HAND_CAPSULES, body_capsules, segment_distance
from remos_sim.errors import InputError, did_you_mean
from remos_sim.fileio import check_output, write_text_atomic
from remos_sim.motion.clip import PairClip, save_pair
from remos_sim.skeleton import SMPLH52
from remos_sim.synth import chain as chains
from remos_sim.synth.chain import CHAIN_INDEX_BASE, CHAINS, build_chain
from remos_sim.synth.checks import (
    G,
    contact_distance,
    pelvis_acceleration,
    penetration_outside_contacts,
    planted_twist,
    surface_distance,
)
from remos_sim.synth.families import FAMILY_MODULES, family_module
from remos_sim.synth.families._common import new_ctx
from remos_sim.synth.person import SIDES
from remos_sim.synth.scene import capsule_segments, close_hands, part_capsules
from remos_sim.synth.staging import SETUPS

FAMILIES: tuple[str, ...] = FAMILY_MODULES
V4_FAMILIES: tuple[str, ...] = FAMILY_MODULES[:7]  # the families of the v4 setup (data/synth_v4)
SPLIT_SEEDS = {"train": (0, 1_000_000), "val": (1_000_000, 2_000_000), "test": (2_000_000, 3_000_000)}
SPLIT_FRACTIONS = {"train": 0.8, "val": 0.1, "test": 0.1}
_MAX_ATTEMPTS = 6
_MAX_ATTEMPTS_STAGED = 10  # staged draws also redraw what tests/test_synth.py would fail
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
      setup: ``real`` (both persons walk in from 1-4 m apart facing anywhere, interact, and stay,
        step back or walk off: :mod:`remos_sim.synth.staging`) or ``v4`` (the generator that made
        data/synth_v4 and the shipped model's data, bit for bit: persons placed at the meeting).
    """

    seconds: float = 4.0
    fps: float = 20.0
    check_penetration: bool = True
    setup: str = "real"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.fps) and 5.0 <= self.fps <= 240.0):
            raise InputError(f"fps must be between 5 and 240, got {self.fps}")
        if not (np.isfinite(self.seconds) and 0.0 < self.seconds <= 120.0):
            raise InputError(f"seconds must be in (0, 120], got {self.seconds}")
        if self.setup not in SETUPS:
            raise InputError(f"setup must be one of {', '.join(SETUPS)}; got {self.setup!r}")

    @property
    def n_frames(self) -> int:
        return int(round(self.seconds * self.fps))

    @property
    def families(self) -> tuple[str, ...]:
        """The families a data set of this setup draws from by default: in the real setup the ten,
        and the chained scenes (:data:`CHAINS`) that fit into clips of this length (8 s or more)."""
        if self.setup == "v4":
            return V4_FAMILIES
        return FAMILIES + tuple(c for c in CHAINS if chains.min_seconds(c) <= self.seconds)


def check_families(families: Sequence[str]) -> tuple[str, ...]:
    """`families` checked against :data:`FAMILIES` and the chains :data:`CHAINS` (the error lists the
    known ones)."""
    fams = tuple(families)
    known = FAMILIES + CHAINS
    if not fams:
        raise InputError(f"no families given; known: {', '.join(known)}")
    bad = [f for f in fams if f not in known]
    if bad:
        raise InputError(f"unknown famil{'y' if len(bad) == 1 else 'ies'} {bad}"
                         f"{did_you_mean(bad[0], known)}; known: {', '.join(known)}")
    return fams


def min_seconds(family: str) -> float:
    """The shortest clip [s] `family` (or chain) can be generated for."""
    name = check_families([family])[0]
    return chains.min_seconds(name) if name in CHAINS else float(family_module(name).MIN_SECONDS)


def generate_clip(family: str, seed: int, config: SynthConfig = SynthConfig()) -> PairClip:
    """One synthetic two-person clip on ``smplh52`` (actor, reactor, fingers), deterministic per seed.

    Raises:
      InputError: for an unknown family, a negative seed, or `config.seconds` too short for `family`.
    """
    check_families([family])
    is_chain = family in CHAINS
    if is_chain and config.setup != "real":
        raise InputError(f"the chained scene {family!r} exists in the real setup only, not in {config.setup!r}")
    if config.seconds < min_seconds(family):
        raise InputError(f"family {family!r} needs clips of at least {min_seconds(family)} s, got {config.seconds} s")
    if int(seed) != seed or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    mods = [family_module(f) for f in (chains.split(family) if is_chain else (family,))]
    fam_idx = CHAIN_INDEX_BASE + CHAINS.index(family) if is_chain else FAMILIES.index(family)
    best = None
    staged = config.setup == "real" and getattr(mods[0], "STAGED", False)
    clearance = min(getattr(m, "HAND_CLEARANCE", TOUCH) for m in mods)
    for attempt in range(_MAX_ATTEMPTS_STAGED if staged else _MAX_ATTEMPTS):
        rng = np.random.default_rng([int(seed), fam_idx, attempt])
        if is_chain:
            rngs = (rng, *(np.random.default_rng([int(seed), fam_idx, attempt, k]) for k in (1, 2, 3)))
            built = build_chain(family, rngs=rngs, fps=config.fps, n_frames=config.n_frames)
            ctx, scene, setup = built.ctx, built.scene, built.setup
        else:
            mod = mods[0]
            real_rng = np.random.default_rng([int(seed), fam_idx, attempt, 1]) if config.setup == "real" else None
            ctx = new_ctx(rng, config.fps, config.n_frames, staging_rng=real_rng if staged else None, body_rng=real_rng,
                          core_min=getattr(mod, "CORE_SECONDS", 2.2), core_lead=getattr(mod, "CORE_LEAD", 0.5))
            scene = mod.build(ctx)
            setup = ctx.staged
        close_hands(scene)
        depth = 0.0
        if config.check_penetration:
            records = [c.record() for c in scene.contacts]
            depth = float(penetration_outside_contacts(scene.actor.joints, scene.reactor.joints, records).max())
        if staged and not _feasible(scene, config.fps, clearance):
            depth += 1.0  # a staged walk the feet or the floor cannot carry: redraw it
        if best is None or depth < best[0]:
            best = (depth, attempt, ctx, scene, setup)
        if depth <= _MAX_DEPTH:
            break
    depth, attempt, ctx, scene, setup = best  # the draw that overlaps least where every draw overlaps
    actor, reactor = scene.actor.joints, scene.reactor.joints
    scene.contacts = [_snap(c, actor, reactor) for c in scene.contacts]
    meta = {
        "source": "synthetic",
        "family": family,
        **({"families": list(chains.split(family))} if is_chain else {}),
        "seed": int(seed),
        "attempt": attempt,
        "fps": config.fps,
        "contacts": [c.record() for c in scene.contacts],
        "params": {**ctx.params, **(scene.params if is_chain else {family: scene.params}),
                   **({"setup": setup} if setup else {})},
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
    return clip.with_record(
        "synth", family=family, seed=int(seed), seconds=config.seconds, fps=config.fps, setup=config.setup
    )


def _feasible(scene, fps: float, clearance: float) -> bool:
    """Whether a staged draw keeps what tests/test_synth.py holds every clip to: hands on their planned
    parts during contacts, at least `clearance` [m] off the partner outside them (3 frames on either
    side), pelvis accelerations and hip turns a humanoid can do (with a margin)."""
    actor, reactor = scene.actor.joints, scene.reactor.joints
    near = np.zeros((actor.shape[0], 2, 2), dtype=bool)
    for c in scene.contacts:
        d = contact_distance(actor[c.start : c.end], reactor[c.start : c.end], c.record())
        if c.end > c.start and d.max() > 0.8 * TOUCH:
            return False  # a hand that cannot reach its planned part (a partner still too far)
        if c.kind == "grasp" and c.end > c.start and _fingers_resting(scene, c) < 3:
            return False
        # Hands closing on each other meet fingers first: their last 0.4 s of reach is theirs too.
        m = int(round(0.4 * fps)) if c.kind == "grasp" and c.part.endswith("_hand") else 4
        for who, hand in ((c.who, c.hand), ("reactor" if c.who == "actor" else "actor", c.part)):
            if hand.endswith("_hand"):
                near[max(0, c.start - m) : c.end + m, ("actor", "reactor").index(who), SIDES.index(hand[:-5])] = True
    if not _hands_clear(actor, reactor, [c.record() for c in scene.contacts], near, clearance):
        return False
    for x in (scene.actor.joints, scene.reactor.joints):
        horiz, vert = pelvis_acceleration(x, fps)
        if horiz.max() > 0.9 * G or -vert.min() > 0.9 * G or vert.max() > 2.5 * G:
            return False
        if planted_twist(x) > np.radians(80.0) or x[:, 0, 2].min() < 0.72 * x[:, 0, 2].max():
            return False
    return True


def _hands_clear(actor, reactor, contacts, near, clearance: float) -> bool:
    """Whether every hand (palm and fingers) keeps `clearance` [m] off the partner where `near`
    (N, 2, 2) is false, and overlaps nothing but its planned part by more than 1 cm where true.

    Only frames and partner capsules within a hand's length (0.25 m) of the wrist are measured (the
    full capsule check is the slow part of a draw).
    """
    caps = body_capsules(SMPLH52)
    for p, (x, y) in enumerate(((actor, reactor), (reactor, actor))):
        a, b, r = capsule_segments(y)
        for k, side in enumerate(SIDES):
            w = x[:, SMPLH52.wrists[k]]
            wd = segment_distance(w[:, None], w[:, None], a, b) - r  # (N, C) wrist to each capsule [m]
            frames = np.flatnonzero(wd.min(1) < 0.25)
            if len(frames) == 0:
                continue
            cand = np.flatnonzero((wd[frames] < 0.25).any(0))
            h = np.asarray([caps.names.index(n) for n in HAND_CAPSULES[side]])
            d = surface_distance(x[frames], y[frames], h, cand).min(1)  # (F, |cand|)
            free = ~near[frames, p, k]
            if free.any() and d[free].min() <= clearance:
                return False
            me = f"{('actor', 'reactor')[p]}:{side}_hand"
            for c in contacts:
                if me not in (c["hand"], c["other"]):
                    continue
                # What this hand may touch: the planned part, or the partner's hand that holds it.
                if c["hand"] == me:
                    ok = part_capsules(c["other"].split(":")[1])
                else:
                    ok = [caps.names.index(n) for n in HAND_CAPSULES[c["hand"].split(":")[1].split("_")[0]]]
                on = (frames >= c["start"] - 3) & (frames < c["end"] + 3)
                d[np.ix_(on, np.isin(cand, ok))] = np.inf
            if (~free).any() and d[~free].min() < -0.01:
                return False
    return True


def _fingers_resting(scene, c) -> int:
    """How many fingers of a grasping hand rest on the partner's part (within -5..6 mm) at the middle
    of the contact."""
    x, y = scene.actor.joints, scene.reactor.joints
    if c.who == "reactor":
        x, y = y, x
    mid = (c.start + c.end) // 2
    side = c.hand.split("_")[0]
    names = body_capsules(SMPLH52).names
    part = part_capsules(c.part)
    n = 0
    for f in ("index", "middle", "pinky", "ring", "thumb"):
        idx = np.asarray([names.index(f"{side}_{f}{k}") for k in ("2", "3", "_tip")])
        d = surface_distance(x[mid : mid + 1], y[mid : mid + 1], idx, part).min()
        n += int(-0.005 < d < 0.006)
    return n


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
    families: Sequence[str] | None = None,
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
    content. `families` defaults to the setup's (:attr:`SynthConfig.families`).

    Raises:
      InputError: bad counts, families, split, or seconds too short for a family.
      OutputExistsError: a clip file or dataset.json exists and `overwrite` is false (checked
        before anything is written).
    """
    fams = check_families(config.families if families is None else families)
    if config.setup == "v4" and set(fams) - set(V4_FAMILIES):
        raise InputError(f"families {sorted(set(fams) - set(V4_FAMILIES))} are not in the v4 setup "
                         f"(its families: {', '.join(V4_FAMILIES)})")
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
        "setup": config.setup,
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
