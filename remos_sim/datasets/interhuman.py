"""InterHuman (InterGen): ``motions_processed/person1|person2/<id>.npy`` to pair files.

Layout (../shared/DATA-FORMATS.md, from tr3e/InterGen): ``SRC/motions_processed/person1/<id>.npy`` and
``person2/<id>.npy``, paired by file name; rows of 492 floats whose first 186 are 62 global joint
positions (22 SMPL body joints, then 40 placeholder hand joints), metres, Z up, 30 fps. The splits are
``SRC/{train,val,test}.txt`` (one id a line) and ``SRC/ignore_list.txt``; InterGen drops sequences of
fewer than 15 frames. Only the 22 body joints are kept (``smplh22``); the clips are body-only.

InterHuman has no actor/reactor labels: the actor is ``person1``, ``person2``, or (the paper's choice)
one of them at random per clip, from `seed` and the clip id, so the choice does not depend on which
other clips are imported.
"""

from __future__ import annotations

import dataclasses
import zlib
from pathlib import Path

import numpy as np

from remos_sim.datasets.common import (
    ClipData,
    ClipTask,
    ImportPlan,
    SkipClip,
    check_same_length,
    require_dir,
)
from remos_sim.errors import InputError
from remos_sim.skeleton import SMPLH22

FPS = 30.0
ROW = 492  # 62 x 3 positions + 51 x 6 rotations
BODY = 22
MIN_FRAMES = 15  # InterGen's load_motion drops shorter sequences
SPLITS = ("train", "val", "test")
ACTOR_RULES = ("random", "person1", "person2")


@dataclasses.dataclass(frozen=True, kw_only=True)
class InterHumanConfig:
    """How InterHuman becomes pair files.

    Attributes:
      actor: ``random`` (the paper: one person at random per clip), ``person1`` or ``person2``.
      seed: seed of the random actor choice.
      min_frames: clips shorter than this are skipped (InterGen: 15).
      fps: frames per second [1/s] (InterHuman: 30).
    """

    actor: str = "random"
    seed: int = 0
    min_frames: int = MIN_FRAMES
    fps: float = FPS

    def __post_init__(self) -> None:
        if self.actor not in ACTOR_RULES:
            raise InputError(f"actor rule must be one of {', '.join(ACTOR_RULES)}, got {self.actor!r}")


def actor_is_person2(clip_id: str, *, rule: str, seed: int) -> bool:
    """Whether person2 is the actor of clip `clip_id` under `rule`."""
    if rule == "person1":
        return False
    if rule == "person2":
        return True
    rng = np.random.default_rng([seed, zlib.crc32(clip_id.encode())])
    return bool(rng.integers(2))


def read_ids(path: Path) -> list[str]:
    """Clip ids of a split or ignore file: one a line, blank lines and a ``.npy`` suffix ignored."""
    ids = []
    for line in path.read_text().splitlines():
        s = line.strip()
        if s:
            ids.append(s[:-4] if s.endswith(".npy") else s)
    return ids


def read_positions(path: Path) -> np.ndarray:
    """(T, 22, 3) float32 body joint positions [m] of one processed InterHuman file."""
    try:
        m = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as e:
        raise InputError(f"{path}: not a readable .npy array ({e})") from None
    if m.ndim != 2 or m.shape[1] != ROW:
        raise InputError(
            f"{path}: expected a (T, {ROW}) array (62 x 3 positions + 51 x 6 rotations), got shape {m.shape}"
        )
    if m.dtype.kind not in "fiu":
        raise InputError(f"{path}: expected numbers, got dtype {m.dtype}")
    return m[:, : BODY * 3].reshape(-1, BODY, 3).astype(np.float32)


def plan(src: str | Path, config: InterHumanConfig = InterHumanConfig()) -> ImportPlan:
    """Lists the clips of an InterHuman folder (see the module docstring).

    Raises:
      InputError: for a missing ``motions_processed/person1`` or ``person2`` folder, or a clip whose
        other person is missing.
    """
    src = Path(src)
    require_dir(src, "an InterHuman folder with motions_processed/")
    mp = src / "motions_processed"
    p1 = require_dir(mp / "person1", "motions_processed/person1 (InterHuman's processed motions)")
    p2 = require_dir(mp / "person2", "motions_processed/person2 (InterHuman's processed motions)")
    ids1 = {p.stem for p in p1.glob("*.npy")}
    ids2 = {p.stem for p in p2.glob("*.npy")}
    if not ids1 and not ids2:
        raise InputError(f"{mp}: no .npy files in person1/ or person2/")
    lonely = sorted(ids1 ^ ids2, key=_id_key)
    if lonely:
        i = lonely[0]
        have, miss = ("person1", "person2") if i in ids1 else ("person2", "person1")
        raise InputError(
            f"{mp}: clip {i} has {have}/{i}.npy but no {miss}/{i}.npy"
            + (f" ({len(lonely)} clips lack a person)" if len(lonely) > 1 else "")
        )
    ids = sorted(ids1, key=_id_key)

    ignore_file = src / "ignore_list.txt"
    ignore = set(read_ids(ignore_file)) if ignore_file.is_file() else set()
    split_files = {s: src / f"{s}.txt" for s in SPLITS if (src / f"{s}.txt").is_file()}
    skipped: list[tuple[str, str]] = []
    notes = [
        "InterHuman has no actor/reactor labels; actor: "
        + ("person1 or person2 at random per clip (seed "
           f"{config.seed}), as the paper does" if config.actor == "random" else config.actor)
    ]  # fmt: skip
    membership: dict[str, str] = {}
    if split_files:
        for s, f in split_files.items():
            for i in read_ids(f):
                membership.setdefault(i, s)
        missing = sorted(set(membership) - set(ids), key=_id_key)
        for i in missing:
            skipped.append((f"{membership[i]}.txt:{i}", "listed in the split file but has no motion file"))
        rule = "InterGen's split files " + ", ".join(f"{s}.txt" for s in split_files)
    else:
        rule = "no split files (train.txt, val.txt, test.txt) in the source: every clip in 'all'"
        notes.append(f"{src} has no split files; all clips are written to all/")

    tasks = []
    for i in ids:
        where = f"motions_processed/*/{i}.npy"
        if i in ignore:
            skipped.append((where, "in ignore_list.txt"))
            continue
        split = membership.get(i) if split_files else "all"
        if split is None:
            skipped.append((where, "not in any split file"))
            continue
        tasks.append(ClipTask(name=i, split=split, source=where, read=_reader(p1 / f"{i}.npy", p2 / f"{i}.npy",
                                                                               i, config)))  # fmt: skip
    return ImportPlan(
        format="interhuman",
        source=src,
        skeleton=SMPLH22,
        fps=config.fps,
        body_only=True,
        tasks=tuple(tasks),
        skipped=tuple(skipped),
        split_rule=rule,
        notes=tuple(notes),
        options=dataclasses.asdict(config),
    )


def _reader(f1: Path, f2: Path, clip_id: str, config: InterHumanConfig):
    def read() -> ClipData:
        x1, x2 = read_positions(f1), read_positions(f2)
        check_same_length(f"clip {clip_id}", x1, x2, ("person1", "person2"))
        if len(x1) < config.min_frames:
            raise SkipClip(f"{len(x1)} frames, fewer than {config.min_frames} (InterGen drops these)")
        swap = actor_is_person2(clip_id, rule=config.actor, seed=config.seed)
        actor, reactor = (x2, x1) if swap else (x1, x2)
        return ClipData(actor_w=actor, reactor_w=reactor, info={"actor": "person2" if swap else "person1"})

    return read


def _id_key(s: str) -> tuple[int, int | str]:
    return (0, int(s)) if s.isdigit() else (1, s)
