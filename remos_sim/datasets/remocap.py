"""ReMoCap (the paper's data set): LindyHop and Ninjutsu pairs to pair files on ``remocap69``.

Layout (../shared/DATA-FORMATS.md, from anindita127/ReMoS):
  - LindyHop: ``LindyHop/{train,test}/seq_N/{0,1}/motion.bvh``, ``motion_worldpose.csv`` (or
    ``motion_worldpos.csv``, the spelling ReMoS's code reads), 50 fps.
  - Ninjutsu: ``Ninjutsu/{train,test}/shot_NNN/{0,1}.bvh``, ``{0,1}_worldpose.csv`` (or ``_worldpos``),
    25 fps.
Folder/file 0 is the actor, 1 the reactor. SRC may be the data set root (then ``subset`` picks
LindyHop or Ninjutsu where both are there), a subset folder, or a split folder; a folder without
``train``/``test`` gives the split ``all``.

Two readers, both giving the 69 joints of ``remocap69`` (27 body + 21 per hand) in the CSV order:
  - ``bvh`` (preferred): :func:`remos_sim.motion.bvh.read_bvh` and forward kinematics with the BVH's
    own CHANNELS order (not the order ReMoS's rotation code assumes, which DATA-FORMATS.md flags as
    suspect); End Sites become the ``<parent>End`` joints.
  - ``csv``: the bvh-converter world positions: a header, a Time column, then ``Joint.X/Y/Z`` for 69
    joints in pre-order with End Sites named ``<parent>End``.
Both: millimetres to metres, Y up to Z up. The clips keep their finger joints (not body-only).
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np

from remos_sim.datasets.common import ClipData, ClipTask, ImportPlan, check_same_length, rel, require_dir, to_z_up
from remos_sim.errors import InputError
from remos_sim.motion.units import unit_scale
from remos_sim.skeleton import REMOCAP69

SUBSETS = {"lindyhop": ("LindyHop", 50.0), "ninjutsu": ("Ninjutsu", 25.0)}
SOURCES = ("auto", "bvh", "csv")
CSV_SPELLINGS = ("worldpose", "worldpos")
_SUFFIX = re.compile(r"^(.*?)[._ ]?([XYZxyz])$")


@dataclasses.dataclass(frozen=True, kw_only=True)
class RemocapConfig:
    """How ReMoCap becomes pair files.

    Attributes:
      subset: ``lindyhop`` or ``ninjutsu``; None to find it from SRC.
      source: ``auto`` (BVH where there is one, else CSV), ``bvh`` or ``csv``.
      fps: frames per second [1/s]; None for the documented rate (LindyHop 50, Ninjutsu 25).
      units: the files' length units (ReMoCap: mm).
    """

    subset: str | None = None
    source: str = "auto"
    fps: float | None = None
    units: str = "mm"

    def __post_init__(self) -> None:
        if self.subset is not None and self.subset not in SUBSETS:
            raise InputError(f"ReMoCap subset must be one of {', '.join(SUBSETS)}, got {self.subset!r}")
        if self.source not in SOURCES:
            raise InputError(f"ReMoCap source must be one of {', '.join(SOURCES)}, got {self.source!r}")
        unit_scale(self.units)


# Readers -----------------------------------------------------------------------------------------


def read_worldpos_csv(path: Path) -> tuple[np.ndarray, tuple[str, ...], np.ndarray | None]:
    """One bvh-converter world-position CSV.

    Returns:
      (T, J, 3) float64 positions [file units, Y up], the J joint names of the header, and the (T,)
      Time column [s] (None where the header has none).
    Raises:
      InputError: for a header that is not Time + Joint.X/Y/Z triples, or rows of another width.
    """
    with open(path, encoding="utf-8", errors="replace") as f:
        header = f.readline().strip()
    cols = [c.strip() for c in header.split(",")]
    has_time = bool(cols) and cols[0].lower() == "time"
    pos = cols[1:] if has_time else cols
    if len(pos) % 3:
        raise InputError(
            f"{path}: {len(pos)} position columns in the header; expected Joint.X, Joint.Y, Joint.Z triples"
        )
    names = []
    for k in range(0, len(pos), 3):
        parts = [_SUFFIX.match(c) for c in pos[k : k + 3]]
        axes = [p.group(2).upper() for p in parts if p]
        if len(axes) != 3 or axes != ["X", "Y", "Z"] or len({p.group(1) for p in parts}) != 1:
            raise InputError(f"{path}: header columns {pos[k:k + 3]} are not one joint's .X, .Y, .Z")
        names.append(parts[0].group(1))
    width = len(cols)
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, dtype=np.float64, ndmin=2)
    except ValueError as e:
        raise InputError(f"{path}: rows must hold {width} numbers like the header ({e})") from None
    if data.shape[0] == 0:
        raise InputError(f"{path}: no rows after the header")
    if data.shape[1] != width:
        raise InputError(f"{path}: rows hold {data.shape[1]} values, the header {width} columns")
    time = data[:, 0] if has_time else None
    return data[:, 1:].reshape(len(data), -1, 3) if has_time else data.reshape(len(data), -1, 3), tuple(names), time


def read_bvh_joints(path: Path) -> tuple[np.ndarray, tuple[str, ...], tuple[str | None, ...], float]:
    """A BVH file's joints and End Sites by forward kinematics in the BVH's own channel order.

    Returns:
      (T, J + E, 3) float64 positions [file units, file axes], their names (End Sites named
      ``<parent>End``), each one's parent name (None for the root), and the frame time [s].
    """
    from remos_sim.motion.bvh import bvh_positions, read_bvh

    m = read_bvh(path)
    h = m.hierarchy
    names = list(h.names) + [f"{h.names[p]}End" for p in h.end_site_parents]
    parents = [None if p < 0 else h.names[p] for p in h.parents] + [h.names[p] for p in h.end_site_parents]
    return bvh_positions(m, end_sites=True), tuple(names), tuple(parents), m.frame_time


def map_names(found: tuple[str, ...], where: Path, *, by_position_ok: bool) -> tuple[np.ndarray, str]:
    """(69,) column of each remocap69 joint among `found`, and how the names matched.

    Exact names are matched by name (any order). Otherwise, with `by_position_ok` and 69 names, the
    columns are taken in the documented order (the names the notes give are not certain).
    """
    want = REMOCAP69.joint_names
    if set(want) <= set(found):
        idx = np.asarray([found.index(n) for n in want], dtype=np.int64)
        return idx, "names match remocap69" + (" (in its order)" if tuple(found) == want else " (reordered)")
    missing = [n for n in want if n not in found]
    if by_position_ok and len(found) == len(want):
        diff = [f"{f}->{w}" for f, w in zip(found, want, strict=True) if f != w]
        return np.arange(len(want)), f"names differ at {len(diff)} joints, taken by position ({', '.join(diff[:4])}...)"
    raise InputError(
        f"{where}: expected ReMoCap's 69 joints (remocap69); found {len(found)} joints, lacking {missing[:5]}"
        + (f" and {len(missing) - 5} more" if len(missing) > 5 else "")
    )


# Planning ----------------------------------------------------------------------------------------


def _find_subset(src: Path, config: RemocapConfig) -> tuple[str, Path]:
    """(subset key, folder holding the splits or the clips)."""
    for key, (name, _) in SUBSETS.items():
        if src.name.lower() == name.lower():
            return key, src
    inner = {k: src / n for k, (n, _) in SUBSETS.items() if (src / n).is_dir()}
    if config.subset is not None and config.subset in inner:
        return config.subset, inner[config.subset]
    if len(inner) == 1 and config.subset is None:
        return next(iter(inner.items()))
    if len(inner) == 2:
        raise InputError(f"{src}: holds both LindyHop/ and Ninjutsu/ (their rates differ); choose one with --subset")
    # A split folder or a folder of clips: tell the subsets apart by the clip folder names.
    near = [d for d in src.iterdir() if d.is_dir()]
    near += [g for d in near for g in d.iterdir() if g.is_dir()]
    clips = [d.name for d in near if re.match(r"^(seq|shot)_\d+$", d.name)]
    kinds = {"lindyhop" if c.startswith("seq") else "ninjutsu" for c in clips}
    if config.subset is not None:
        return config.subset, src
    if len(kinds) == 1:
        return kinds.pop(), src
    raise InputError(
        f"{src}: not a ReMoCap folder: expected LindyHop/ or Ninjutsu/, {{train,test}}/ with seq_N/ (LindyHop) "
        f"or shot_NNN/ (Ninjutsu) folders, or --subset"
    )


def _person_files(clip_dir: Path, p: str, subset: str) -> tuple[Path | None, Path | None]:
    """(BVH, world-position CSV) of person `p` ('0' or '1') of a clip, None where missing."""
    if subset == "lindyhop":
        base, stem = clip_dir / p, "motion"
    else:
        base, stem = clip_dir, p
    bvh = base / f"{stem}.bvh"
    csv = next((base / f"{stem}_{s}.csv" for s in CSV_SPELLINGS if (base / f"{stem}_{s}.csv").is_file()), None)
    return (bvh if bvh.is_file() else None), csv


def _clip_number(name: str) -> tuple[int, str]:
    m = re.search(r"(\d+)$", name)
    return (int(m.group(1)) if m else 1 << 30, name)


def plan(src: str | Path, config: RemocapConfig = RemocapConfig()) -> ImportPlan:
    """Lists the clips of a ReMoCap folder and checks each has both persons.

    Raises:
      InputError: for a folder that is not ReMoCap's layout or a clip without person 0 or 1.
    """
    src = Path(src)
    require_dir(src, "a ReMoCap folder (LindyHop/ or Ninjutsu/)")
    subset, root = _find_subset(src, config)
    pattern = re.compile(r"^seq_\d+$" if subset == "lindyhop" else r"^shot_\d+$")
    dirs = sorted(d for d in root.iterdir() if d.is_dir())
    here = [d for d in dirs if pattern.match(d.name)]
    split_dirs = {d.name: d for d in dirs
                  if not pattern.match(d.name) and any(pattern.match(c.name) for c in d.iterdir() if c.is_dir())}
    if here and split_dirs:
        raise InputError(f"{root}: holds clip folders beside split folders {sorted(split_dirs)}; use one layout")
    splits = split_dirs or ({"all": root} if here else {})
    if not splits:
        raise InputError(f"{root}: no {'seq_N' if subset == 'lindyhop' else 'shot_NNN'} clip folders found")
    fps = config.fps or SUBSETS[subset][1]
    tasks, kinds = [], set()
    for split, d in splits.items():
        clip_dirs = sorted((c for c in d.iterdir() if c.is_dir() and pattern.match(c.name)),
                           key=lambda c: _clip_number(c.name))  # fmt: skip
        for c in clip_dirs:
            files = {p: _person_files(c, p, subset) for p in ("0", "1")}
            for p, (bvh, csv) in files.items():
                if bvh is None and csv is None:
                    want = (f"{p}/motion.bvh or {p}/motion_worldpose.csv" if subset == "lindyhop"
                            else f"{p}.bvh or {p}_worldpose.csv")  # fmt: skip
                    raise InputError(f"{c}: person {p} is missing (expected {want})")
            use = {}
            for p, (bvh, csv) in files.items():
                if config.source == "bvh" and bvh is None:
                    raise InputError(f"{c}: person {p} has no BVH file (--source bvh)")
                if config.source == "csv" and csv is None:
                    raise InputError(f"{c}: person {p} has no world-position CSV (--source csv)")
                use[p] = ("bvh", bvh) if (config.source in ("auto", "bvh") and bvh is not None) else ("csv", csv)
            kinds |= {k for k, _ in use.values()}
            both = {p: f for p, f in files.items() if f[0] is not None and f[1] is not None}
            tasks.append(ClipTask(name=c.name, split=split, source=rel(c, src), read=_reader(c, use, both, config)))
    rule = ("the source's split folders " + ", ".join(splits)) if "all" not in splits else "no split folders: 'all'"
    notes = [
        f"subset {SUBSETS[subset][0]}, documented rate {SUBSETS[subset][1]:g} fps, written at {fps:g} fps",
        f"read from {' and '.join(sorted(kinds))} files; folder/file 0 is the actor, 1 the reactor; "
        f"{config.units} -> m, Y up -> Z up",
    ]
    return ImportPlan(
        format="remocap", source=src, skeleton=REMOCAP69, fps=float(fps), body_only=False, tasks=tuple(tasks),
        split_rule=rule, notes=tuple(notes), options={**dataclasses.asdict(config), "subset": subset},
        summarize=lambda infos: _summarize(infos, fps),
    )  # fmt: skip


def _read_person(kind: str, path: Path, config: RemocapConfig) -> tuple[np.ndarray, dict]:
    """(T, 69, 3) float64 positions [m], Z up, and what was found about the file."""
    info: dict = {}
    if kind == "csv":
        x, names, time = read_worldpos_csv(path)
        idx, how = map_names(names, path, by_position_ok=True)
        if time is not None and len(time) > 1:
            dt = np.diff(time)
            if np.all(dt > 0):
                info["file_fps"] = round(float(1.0 / np.median(dt)), 4)
    else:
        x, names, parents, frame_time = read_bvh_joints(path)
        idx, how = map_names(names, path, by_position_ok=False)
        info["file_fps"] = round(1.0 / frame_time, 4)
        bad = [REMOCAP69.joint_names[j] for j, p in enumerate(REMOCAP69.parents)
               if (None if p < 0 else REMOCAP69.joint_names[p]) != parents[idx[j]]]  # fmt: skip
        info["bvh_parents"] = "match remocap69" if not bad else f"differ at {bad[:4]}"
    info["names"] = how
    return to_z_up(x[:, idx] * unit_scale(config.units), "y"), info


def _reader(clip_dir: Path, use: dict, both: dict, config: RemocapConfig):
    def read() -> ClipData:
        (k0, f0), (k1, f1) = use["0"], use["1"]
        a, ia = _read_person(k0, f0, config)
        r, ir = _read_person(k1, f1, config)
        check_same_length(str(clip_dir), a, r, ("person 0", "person 1"))
        info = {"read_from": k0 if k0 == k1 else f"{k0}/{k1}", "file_fps": ia.get("file_fps"),
                "names": ia["names"]}  # fmt: skip
        if "bvh_parents" in ia:
            info["bvh_parents"] = ia["bvh_parents"]
        # Where both a BVH and a CSV exist, the other one checks the reading (Euler order, units).
        if k0 == "bvh" and "0" in both:
            other, _ = _read_person("csv", both["0"][1], config)
            if other.shape == a.shape:
                info["bvh_vs_csv_max_m"] = round(float(np.abs(other - a).max()), 6)
        return ClipData(actor_w=a.astype(np.float32), reactor_w=r.astype(np.float32), info=info)

    return read


def _summarize(infos: list[dict], fps: float) -> list[str]:
    out = []
    rates = sorted({i["file_fps"] for i in infos if i.get("file_fps")})
    if rates:
        off = [r for r in rates if abs(r - fps) > 0.01 * fps]
        found = ", ".join(f"{r:g}" for r in rates)
        out.append(f"frame rate in the files: {found} fps"
                   + (f"; differs from the {fps:g} fps written: pass --fps" if off else " (as documented)"))
    hows = sorted({i["names"] for i in infos})
    out.append("joint names: " + "; ".join(hows))
    par = sorted({i["bvh_parents"] for i in infos if "bvh_parents" in i})
    if par:
        out.append("BVH hierarchy vs remocap69 parents: " + "; ".join(par))
    cross = [i["bvh_vs_csv_max_m"] for i in infos if "bvh_vs_csv_max_m" in i]
    if cross:
        out.append(
            f"BVH forward kinematics (the BVH's channel order) vs the world-position CSV: max difference "
            f"{1000 * max(cross):.3f} mm over {len(cross)} clips"
            + (" - they disagree: the Euler order or units are misread" if max(cross) > 0.005 else "")
        )
    return out
