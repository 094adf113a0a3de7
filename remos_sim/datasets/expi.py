"""ExPI (extreme pose interaction): ``acro{1,2}/<action><n>/mocap_cleaned.tsv`` to pair files.

Layout (../shared/DATA-FORMATS.md, from GUO-W/MultiMotion and ExPI_toolbox): one file per sequence,
comma-separated despite its name, a header line, then rows of 108 floats: 36 joints x (x, y, z), joints
0-17 the leader (``m-*``), 18-35 the follower (``f-*``), each in the order of
:data:`~remos_sim.skeleton.EXPI_FILE_JOINTS`; millimetres, Z up, 25 fps. Two sequences hold NaN.

The leader is the actor and the follower the reactor (the paper synthesizes the follower). The paper
keeps 16 joints (``expi16``: the lhead/rhead markers dropped); ``joints=18`` keeps all (``expi18``).
Frames with NaN in a kept joint of either person are dropped and counted per clip (the format says they
occur); a wrong column count is a structural error.

Split protocols (ExPI's, hard-coded in its loader): ``common``, the common-action split: the actions
both couples perform, acro2 for training and acro1 for testing (the paper's protocol); ``unseen``: the
common actions of both couples for training, the other actions for testing; ``none``: every sequence
in ``all``. Which actions are common is found from the folder names (``<action><n>``).
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np

from remos_sim.datasets.common import ClipData, ClipTask, ImportPlan, SkipClip, rel, require_dir
from remos_sim.errors import InputError
from remos_sim.motion.units import unit_scale
from remos_sim.skeleton import EXPI16, EXPI18, EXPI_FILE_JOINTS

FPS = 25.0
FILE = "mocap_cleaned.tsv"
COLUMNS = 108  # 36 joints x 3
PROTOCOLS = ("common", "unseen", "none")


@dataclasses.dataclass(frozen=True, kw_only=True)
class ExpiConfig:
    """How ExPI becomes pair files.

    Attributes:
      protocol: ``common`` (the paper's), ``unseen`` or ``none`` (see the module docstring).
      joints: 16 (the paper: lhead and rhead dropped) or 18.
      fps: frames per second [1/s] (ExPI: 25).
    """

    protocol: str = "common"
    joints: int = 16
    fps: float = FPS

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise InputError(f"ExPI protocol must be one of {', '.join(PROTOCOLS)}, got {self.protocol!r}")
        if self.joints not in (16, 18):
            raise InputError(f"ExPI joints must be 16 or 18, got {self.joints}")


def action_of(sequence: str) -> str:
    """The action of a sequence folder ``<action><n>``: the name without its trailing number."""
    return re.sub(r"[-_]?\d+$", "", sequence)


def read_tsv(path: Path) -> tuple[np.ndarray, dict]:
    """(T, 36, 3) float64 positions [mm] of one ``mocap_cleaned.tsv`` (NaN kept), and what was found.

    Raises:
      InputError: for a file without rows, or a header or row without 108 values.
    """
    lines = path.read_text().splitlines()
    if len(lines) < 2:
        raise InputError(f"{path}: expected a header and rows of {COLUMNS} values, found {len(lines)} lines")
    header = lines[0]
    delim = "\t" if "\t" in header and "," not in header else ","
    head = [h.strip() for h in header.split(delim)]
    if len(head) != COLUMNS:
        raise InputError(
            f"{path}: the header has {len(head)} columns; expected {COLUMNS} "
            "(36 joints x 3: leader 0-17, follower 18-35)"
        )
    rows = []
    for k, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        vals = line.split(delim)
        if len(vals) != COLUMNS:
            raise InputError(f"{path}: line {k} has {len(vals)} values; expected {COLUMNS} (36 joints x 3)")
        try:
            rows.append([float(v) if v.strip() else np.nan for v in vals])
        except ValueError as e:
            raise InputError(f"{path}: line {k}: not a number ({e})") from None
    if not rows:
        raise InputError(f"{path}: no data rows after the header")
    found = {"delimiter": "tab" if delim == "\t" else "comma", "header_order": _header_order(head)}
    return np.asarray(rows, dtype=np.float64).reshape(-1, 36, 3), found


def _header_order(head: list[str]) -> str:
    """'matches' where each column names the documented joint (leader ``m-``, follower ``f-``),
    'differs' where it names another one, 'unnamed' where the header names no joints."""
    named = 0
    for c, h in enumerate(head):
        j = c // 3
        person, joint = ("m", "f")[j // 18], EXPI_FILE_JOINTS[j % 18]
        tokens = set(re.split(r"[^a-z]+", h.lower()))
        if tokens & set(EXPI_FILE_JOINTS):
            named += 1
            if joint not in tokens or person not in tokens:
                return f"differs (column {c} is {h!r}, expected {person}-{joint})"
    return "matches" if named == len(head) else "unnamed"


def plan(src: str | Path, config: ExpiConfig = ExpiConfig()) -> ImportPlan:
    """Lists the sequences of an ExPI folder (``SRC/acro1``, ``SRC/acro2``) and assigns splits."""
    src = Path(src)
    require_dir(src, "an ExPI folder with acro1/ and acro2/")
    files = sorted(src.glob(f"acro*/*/{FILE}"))
    if not files:
        raise InputError(f"{src}: no acro*/<action><n>/{FILE} files (expected ExPI's layout)")
    seqs = [(f.parent.parent.name, f.parent.name, f) for f in files]
    actions = {}
    for acro, seq, _ in seqs:
        actions.setdefault(acro, set()).add(action_of(seq))
    common = set.intersection(*actions.values()) if {"acro1", "acro2"} <= set(actions) else set()
    skel = EXPI16 if config.joints == 16 else EXPI18
    cols = np.asarray([EXPI_FILE_JOINTS.index(n) for n in skel.joint_names])
    notes = [
        f"couples found: {sorted(actions)}; actions common to acro1 and acro2: {len(common)} "
        f"({', '.join(sorted(common)) or 'none'})",
        "leader (m-*, joints 0-17) is the actor, follower (f-*, 18-35) the reactor",
    ]
    if config.joints == 16:
        notes.append("16 joints as the paper: its 'thead'/'rhead' read as lhead/rhead (forehead kept); uncertain")
    if config.protocol != "none" and not common:
        raise InputError(
            f"{src}: the {config.protocol!r} protocol needs acro1/ and acro2/ with common actions; found "
            f"{ {k: sorted(v) for k, v in actions.items()} } (use --protocol none)"
        )
    tasks, skipped = [], []
    for acro, seq, f in seqs:
        act = action_of(seq)
        if config.protocol == "common":
            split = None if act not in common else {"acro2": "train", "acro1": "test"}.get(acro)
            why = f"action {act!r} of {acro} is not in the common-action split (acro2 train, acro1 test)"
        elif config.protocol == "unseen":
            split = "train" if act in common else "test"
            why = ""
        else:
            split, why = "all", ""
        if split is None:
            skipped.append((rel(f, src), why))
            continue
        tasks.append(ClipTask(name=f"{acro}_{seq}", split=split, source=rel(f, src), read=_reader(f, cols)))
    rule = {
        "common": "ExPI common-action split: common actions of acro2 -> train, of acro1 -> test",
        "unseen": "ExPI unseen-action split: common actions (both couples) -> train, the others -> test",
        "none": "no split: every sequence in 'all'",
    }[config.protocol]
    return ImportPlan(
        format="expi", source=src, skeleton=skel, fps=config.fps, body_only=True, tasks=tuple(tasks),
        skipped=tuple(skipped), split_rule=rule, notes=tuple(notes), options=dataclasses.asdict(config),
        summarize=_summarize,
    )  # fmt: skip


def _reader(path: Path, cols: np.ndarray):
    def read() -> ClipData:
        x, found = read_tsv(path)
        x = x * unit_scale("mm")  # Z up already
        leader, follower = x[:, :18][:, cols], x[:, 18:][:, cols]
        bad = ~(np.isfinite(leader).all(axis=(1, 2)) & np.isfinite(follower).all(axis=(1, 2)))
        if bad.all():
            raise SkipClip(f"all {len(x)} frames hold NaN")
        keep = ~bad
        gaps = int(np.count_nonzero(np.diff(keep.astype(np.int8)) == 1)) if bad.any() else 0
        interior = gaps - int(bad[0])  # runs of NaN frames with good frames on both sides
        info = {"nan_frames_dropped": int(bad.sum()), "source_frames": len(x), **found}
        if bad.any():
            info["nan_gaps_inside"] = max(interior, 0)
        return ClipData(actor_w=leader[keep].astype(np.float32), reactor_w=follower[keep].astype(np.float32),
                        info=info)  # fmt: skip

    return read


def _summarize(infos: list[dict]) -> list[str]:
    nan = [i for i in infos if i.get("nan_frames_dropped")]
    out = [
        f"NaN frames: {sum(i['nan_frames_dropped'] for i in nan)} dropped in {len(nan)} sequences "
        f"(DATA-FORMATS.md: two sequences have NaN)"
        + (f"; {sum(i.get('nan_gaps_inside', 0) for i in nan)} gaps inside a sequence join frames "
           "that were not adjacent" if nan else "")
    ]  # fmt: skip
    delims = sorted({i["delimiter"] for i in infos})
    orders = sorted({i["header_order"].split(" (")[0] for i in infos})
    out.append(f"file layout found: delimiter {', '.join(delims)}; header joint names vs documented order: "
               + ", ".join(orders))  # fmt: skip
    return out
