"""Contact fidelity: do the contacts an interaction calls for happen, and only those?

A reference lists contacts as :class:`PlannedContact` (a hand of one person, a part of the other,
frames ``[start, end)``): a synthetic clip's planned contacts (``meta_json["contacts"]``,
docs/formats.md; :func:`clip_planned_contacts`) or the contacts a tracked reference reactor made
(:func:`observed_contacts`, for a real pair). Against it, with a tolerance of ``tol`` frames
(``round(FidelityConfig.tolerance_s * fps)``, 3 at 20 fps):

- **recall**: over the planned (contact, frame) events, the share in which the contact's hand (its
  palm, finger and wrist capsules) meets the planned part of the other person in a frame within
  ``+-tol``;
- **precision**: over the touch events (hand, frame), a hand's palm or finger capsules touching any
  capsule of the other person, the share whose hand the reference has touching within ``+-tol``
  frames (as ``hand`` or as ``other`` of a reference contact).

Each at two levels: ``near`` (a near or a MuJoCo contact: within the near margin) and ``touch``
(MuJoCo contacts only, with normal force). The touches come from a simulation's contact record
(:meth:`Touches.from_record`, :meth:`Touches.from_arrays` for SIM.npz keys) or, before any tracking,
from joint positions (:func:`kinematic_touches`: capsule surface distances, ``touch`` an overlap,
``near`` within the margin, recorded by the same rule as the tracker's).

Capsule groups: the parts of :data:`remos_sim.capsules.CONTACT_PARTS` (the capsules the skeleton has,
:func:`~remos_sim.capsules.contact_part_indices`: ``<side>_hand`` is the side's palm, finger and wrist
capsules, or its hand capsule on a skeleton without fingers), and any other name is one capsule.
Pure numpy; counts pool over clips with :func:`pool`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from remos_sim.capsules import CONTACT_PARTS, body_capsules, contact_part_indices
from remos_sim.errors import InputError
from remos_sim.motion.clip import PERSONS
from remos_sim.physics.contacts import HAND_PARTS, ContactRecord
from remos_sim.skeleton import Skeleton

SIDES = ("left", "right")
LEVELS = ("near", "touch")


@dataclasses.dataclass(frozen=True, kw_only=True)
class FidelityConfig:
    """Attributes:
      tolerance_s: a touch within this many seconds of a reference frame counts [s] (+-0.15 s).
      near_margin: kinematic touches only: surfaces this close [m] are a near contact (the
        tracker's ``TrackConfig.hand_contact_margin``).
    """

    tolerance_s: float = 0.15
    near_margin: float = 0.01

    def __post_init__(self) -> None:
        if not 0 <= self.tolerance_s <= 2.0:
            raise InputError(f"tolerance_s must be in [0, 2] s, got {self.tolerance_s}")
        if not 0 <= self.near_margin <= 0.05:
            raise InputError(f"near_margin must be in [0, 0.05] m, got {self.near_margin}")

    def tolerance_frames(self, fps: float) -> int:
        return int(round(self.tolerance_s * fps))


@dataclasses.dataclass(frozen=True, kw_only=True)
class PlannedContact:
    """`hand` (``"reactor:right_hand"``) touches `other` (``"actor:chest"``) on frames [start, end)."""

    hand: str
    other: str
    start: int
    end: int
    kind: str = ""

    def __post_init__(self) -> None:
        for name, v in (("hand", self.hand), ("other", self.other)):
            who = v.split(":", 1)[0]
            if who not in PERSONS or ":" not in v:
                raise InputError(f"a contact's {name} must be 'actor:<part>' or 'reactor:<part>', got {v!r}")
        if self.hand.split(":")[0] == self.other.split(":")[0]:
            raise InputError(f"a contact's hand and other must be different persons, got {self.hand}, {self.other}")
        if self.hand.split(":")[1] not in (f"{s}_hand" for s in SIDES):
            raise InputError(f"a contact's hand must be <person>:left_hand or :right_hand, got {self.hand!r}")
        if not 0 <= self.start <= self.end:
            raise InputError(f"a contact needs 0 <= start <= end, got [{self.start}, {self.end})")


def planned_contacts(meta: Mapping) -> list[PlannedContact]:
    """The planned contacts of a clip's ``meta_json`` (an empty list where it plans none)."""
    out = []
    for c in meta.get("contacts") or []:
        try:
            out.append(PlannedContact(hand=str(c["hand"]), other=str(c["other"]), start=int(c["start"]),
                                      end=int(c["end"]), kind=str(c.get("kind", ""))))
        except (KeyError, TypeError, ValueError) as e:
            raise InputError(f"a planned contact must hold hand, other, start and end, got {c!r}") from e
    return out


def clip_planned_contacts(clip) -> list[PlannedContact]:
    """The planned contacts of a :class:`~remos_sim.motion.clip.PairClip` (from its ``meta``), in the clip's
    roles: a swapped clip's (``meta["swapped"]``, :func:`~remos_sim.motion.augment.swap_roles`) with actor
    and reactor exchanged."""
    meta = clip.meta or {}
    out = planned_contacts(meta)
    if not meta.get("swapped"):
        return out
    role = {"actor": "reactor", "reactor": "actor"}

    def swap(v: str) -> str:
        who, _, part = v.partition(":")
        return f"{role[who]}:{part}"

    return [dataclasses.replace(c, hand=swap(c.hand), other=swap(c.other)) for c in out]


@dataclasses.dataclass(frozen=True, eq=False)
class Touches:
    """Contacts reduced to what the metric reads: (C,) frame, part1/part2 (``actor:<capsule>``,
    ``reactor:<capsule>`` or ``ground``) and near (True: a near contact, False: a MuJoCo contact)."""

    frame: np.ndarray
    part1: np.ndarray
    part2: np.ndarray
    near: np.ndarray

    @classmethod
    def from_record(cls, rec: ContactRecord) -> Touches:
        return cls(np.asarray(rec.frame, np.int64), rec.part1.astype(str), rec.part2.astype(str),
                   np.asarray(rec.near, bool))

    @classmethod
    def from_arrays(cls, arrays: Mapping) -> Touches:
        """From SIM.npz keys (older files without ``contact_near``: a negative depth is near)."""
        return cls.from_record(ContactRecord.from_arrays(arrays))


def _side_capsules(side: str, names: Sequence[str], kinds: Sequence[str], *, wrist: bool) -> set[str]:
    out = {n for n, k in zip(names, kinds, strict=True) if k in HAND_PARTS and n.startswith(side + "_")}
    if wrist and f"{side}_wrist" in names:
        out.add(f"{side}_wrist")
    return out


def part_capsules(part: str, skeleton: Skeleton) -> set[str]:
    """The capsule names (:func:`~remos_sim.capsules.body_capsules`) of contact part `part` (module doc)."""
    caps = body_capsules(skeleton)
    if part in CONTACT_PARTS:
        return {caps.names[i] for i in contact_part_indices(caps, part)}
    if part in caps.names:
        return {part}
    raise InputError(f"unknown contact part {part!r}: expected one of {', '.join(CONTACT_PARTS)} or a capsule name")


def planned_frames_found(contacts: ContactRecord, planned: Sequence[PlannedContact],
                         skeleton: Skeleton) -> tuple[int, int, int]:
    """Strict coverage of planned contacts, without the recall's tolerance: (the planned frames; of them, the
    frames where a planned hand meets its planned part in `contacts`, near or MuJoCo contact; of those, the
    frames with a MuJoCo contact of the two with normal force > 0), each frame counted once over all contacts.
    A hand or part is its capsules (:func:`part_capsules` of `skeleton`), as in :func:`contact_fidelity`."""
    t = Touches.from_record(contacts)
    mujoco = ~t.near & (np.asarray(contacts.force) > 0)
    frames, found, touch = set(), set(), set()
    for c in planned:
        window = set(range(c.start, c.end))
        frames |= window
        (ph, hand), (po, part) = c.hand.split(":", 1), c.other.split(":", 1)
        hit = _between(t, {f"{ph}:{n}" for n in part_capsules(hand, skeleton)},
                       {f"{po}:{n}" for n in part_capsules(part, skeleton)})
        found |= set(t.frame[hit].tolist()) & window
        touch |= set(t.frame[hit & mujoco].tolist()) & window
    return len(frames), len(found), len(touch)


def planned_pairs_mask(planned: Sequence[PlannedContact], *, num_frames: int, fps: float, skeleton: Skeleton,
                       config: FidelityConfig | None = None) -> np.ndarray:
    """(N, C, C) bool over actor x reactor capsules (:func:`~remos_sim.capsules.body_capsules` of
    `skeleton`): True where a reference contact calls for the pair to touch, the contact's hand against its
    part (:func:`part_capsules`), on its frames widened by the recall's ``+-tol`` (module doc)."""
    cfg = config or FidelityConfig()
    caps = body_capsules(skeleton)
    index = {n: i for i, n in enumerate(caps.names)}
    out = np.zeros((num_frames, len(caps), len(caps)), bool)
    tol = cfg.tolerance_frames(fps)
    for c in planned:
        (ph, hand), part = c.hand.split(":", 1), c.other.split(":", 1)[1]
        mine = sorted(index[n] for n in part_capsules(hand, skeleton))
        theirs = sorted(index[n] for n in part_capsules(part, skeleton))
        rows, cols = (mine, theirs) if ph == "actor" else (theirs, mine)
        lo, hi = max(c.start - tol, 0), min(c.end + tol, num_frames)
        if lo < hi:
            out[lo:hi, np.asarray(rows)[:, None], np.asarray(cols)[None, :]] = True
    return out


def _dilate(x: np.ndarray, tol: int) -> np.ndarray:
    """(N,) bool: True within `tol` frames of a True of `x`."""
    if tol <= 0 or not x.any():
        return x.copy()
    return np.convolve(x.astype(np.int64), np.ones(2 * tol + 1, np.int64), mode="same") > 0


def _frames(touches: Touches, sel: np.ndarray, num_frames: int) -> np.ndarray:
    out = np.zeros(num_frames, bool)
    f = touches.frame[sel]
    out[f[(f >= 0) & (f < num_frames)]] = True
    return out


def _between(touches: Touches, a: set[str], b: set[str]) -> np.ndarray:
    """(C,) bool: contacts with one side in full part names `a` and the other in `b`."""
    la, lb = sorted(a), sorted(b)
    p1a, p2b = np.isin(touches.part1, la), np.isin(touches.part2, lb)
    p1b, p2a = np.isin(touches.part1, lb), np.isin(touches.part2, la)
    return (p1a & p2b) | (p1b & p2a)


@dataclasses.dataclass(frozen=True)
class FidelityResult:
    """Counts of the metric (module doc), at the levels ``near`` and ``touch``.

    Attributes:
      planned_frames: planned (contact, frame) events.
      recalled_near, recalled_touch: of them, recalled at each level.
      touch_events_near, touch_events_touch: (hand, frame) touch events at each level.
      matched_near, matched_touch: of them, the ones the reference has (within the tolerance).
    """

    planned_frames: int = 0
    recalled_near: int = 0
    recalled_touch: int = 0
    touch_events_near: int = 0
    touch_events_touch: int = 0
    matched_near: int = 0
    matched_touch: int = 0

    @staticmethod
    def _share(a: int, b: int) -> float:
        return a / b if b else math.nan

    @property
    def recall_near(self) -> float:
        """Share of planned frames recalled by a near or MuJoCo contact (NaN where nothing is planned)."""
        return self._share(self.recalled_near, self.planned_frames)

    @property
    def recall_touch(self) -> float:
        """Share of planned frames recalled by a MuJoCo contact."""
        return self._share(self.recalled_touch, self.planned_frames)

    @property
    def precision_near(self) -> float:
        """Share of near-or-MuJoCo touch events the reference has (NaN where there are none)."""
        return self._share(self.matched_near, self.touch_events_near)

    @property
    def precision_touch(self) -> float:
        """Share of MuJoCo touch events the reference has."""
        return self._share(self.matched_touch, self.touch_events_touch)

    def __add__(self, other: FidelityResult) -> FidelityResult:
        return FidelityResult(*(getattr(self, f.name) + getattr(other, f.name) for f in dataclasses.fields(self)))

    def to_dict(self) -> dict:
        """Counts and the four shares (NaN as None), JSON-ready."""
        out: dict = dataclasses.asdict(self)
        for k in ("recall_near", "recall_touch", "precision_near", "precision_touch"):
            v = getattr(self, k)
            out[k] = None if math.isnan(v) else float(v)
        return out


def pool(results: Iterable[FidelityResult]) -> FidelityResult:
    """The counts of many clips summed (pooled shares weigh every event alike)."""
    out = FidelityResult()
    for r in results:
        out = out + r
    return out


def contact_fidelity(contacts: ContactRecord | Touches | Mapping, planned: Sequence[PlannedContact], *,
                     num_frames: int, fps: float, skeleton: Skeleton,
                     config: FidelityConfig | None = None) -> FidelityResult:
    """Recall and precision of `contacts` against the reference contacts `planned` (module doc).

    Args:
      contacts: a :class:`ContactRecord`, :class:`Touches` or a mapping of SIM.npz contact keys.
      planned: the reference contacts (frames at `fps`; frames outside [0, num_frames) are dropped).
      num_frames: N frames of the clip; fps: its frame rate [1/s].
      skeleton: the skeleton whose capsule names the contacts use (smplh52, or smplh22 body-only).
    """
    cfg = config or FidelityConfig()
    if num_frames < 1 or fps <= 0:
        raise InputError(f"num_frames must be >= 1 and fps > 0, got {num_frames}, {fps}")
    t = contacts if isinstance(contacts, Touches) else (
        Touches.from_record(contacts) if isinstance(contacts, ContactRecord) else Touches.from_arrays(contacts))
    tol = cfg.tolerance_frames(fps)
    levels = {"near": np.ones(len(t.frame), bool), "touch": ~t.near}
    counts = {f.name: 0 for f in dataclasses.fields(FidelityResult)}
    reference: dict[str, np.ndarray] = {}  # per full hand name: the reference's frames of that hand
    for c in planned:
        span = np.zeros(num_frames, bool)
        span[max(c.start, 0):min(c.end, num_frames)] = True
        for h in (c.hand, c.other):
            if h.split(":")[1] in (f"{s}_hand" for s in SIDES):
                reference[h] = reference.get(h, np.zeros(num_frames, bool)) | span
        (ph, hand), (po, part) = c.hand.split(":", 1), c.other.split(":", 1)
        a = {f"{ph}:{n}" for n in part_capsules(hand, skeleton)}
        b = {f"{po}:{n}" for n in part_capsules(part, skeleton)}
        hit = _between(t, a, b)
        counts["planned_frames"] += int(span.sum())
        for lv, keep in levels.items():
            counts[f"recalled_{lv}"] += int((span & _dilate(_frames(t, hit & keep, num_frames), tol)).sum())
    caps = body_capsules(skeleton)
    for who in PERSONS:
        other = PERSONS[1 - PERSONS.index(who)]
        onto = np.char.startswith(t.part1, other + ":") | np.char.startswith(t.part2, other + ":")
        for side in SIDES:
            own = {f"{who}:{n}" for n in _side_capsules(side, caps.names, caps.part, wrist=False)}
            sel = (np.isin(t.part1, sorted(own)) | np.isin(t.part2, sorted(own))) & onto
            ref = _dilate(reference.get(f"{who}:{side}_hand", np.zeros(num_frames, bool)), tol)
            for lv, keep in levels.items():
                ev = _frames(t, sel & keep, num_frames)
                counts[f"touch_events_{lv}"] += int(ev.sum())
                counts[f"matched_{lv}"] += int((ev & ref).sum())
    return FidelityResult(**counts)


def _capsule_parts(skeleton: Skeleton) -> dict[str, str]:
    """Capsule name -> the first contact part (``CONTACT_PARTS`` order, hands as in :func:`part_capsules`)
    holding it, else the capsule's own name."""
    groups = [(part, part_capsules(part, skeleton)) for part in CONTACT_PARTS]
    return {n: next((p for p, g in groups if n in g), n) for n in body_capsules(skeleton).names}


def observed_contacts(contacts: ContactRecord | Touches | Mapping, *, num_frames: int, skeleton: Skeleton,
                      level: str = "near") -> list[PlannedContact]:
    """The hand contacts that happened in `contacts` (e.g. the tracked reference reactor's) as reference
    contacts: one per hand, touched part and run of consecutive frames (``kind`` ``"observed"``).

    `level`: ``near`` counts near and MuJoCo contacts, ``touch`` MuJoCo contacts only.
    """
    if level not in LEVELS:
        raise InputError(f"level must be one of {', '.join(LEVELS)}, got {level!r}")
    t = contacts if isinstance(contacts, Touches) else (
        Touches.from_record(contacts) if isinstance(contacts, ContactRecord) else Touches.from_arrays(contacts))
    caps = body_capsules(skeleton)
    hand_of = {}  # capsule -> side, palm and fingers (the touching hand)
    for side in SIDES:
        for n in _side_capsules(side, caps.names, caps.part, wrist=False):
            hand_of[n] = side
    part_of = _capsule_parts(skeleton)
    frames: dict[tuple[str, str], set[int]] = {}
    for f, p1, p2, near in zip(t.frame, t.part1, t.part2, t.near, strict=True):
        if (level == "touch" and near) or "ground" in (p1, p2):
            continue
        for x, y in ((p1, p2), (p2, p1)):
            wx, cx = x.split(":", 1)
            wy, cy = y.split(":", 1)
            if wx != wy and cx in hand_of:
                key = (f"{wx}:{hand_of[cx]}_hand", f"{wy}:{part_of.get(cy, cy)}")
                frames.setdefault(key, set()).add(int(f))
    out = []
    for (hand, other), fs in sorted(frames.items()):
        x = np.zeros(num_frames + 1, bool)
        idx = np.asarray(sorted(fs))
        x[idx[(idx >= 0) & (idx < num_frames)]] = True
        edges = np.flatnonzero(np.diff(np.concatenate([[False], x])))
        for s, e in zip(edges[::2], edges[1::2], strict=True):
            out.append(PlannedContact(hand=hand, other=other, start=int(s), end=int(e), kind="observed"))
    return out


def kinematic_touches(actor: np.ndarray, reactor: np.ndarray, skeleton: Skeleton,
                      config: FidelityConfig | None = None) -> Touches:
    """The touches of two persons' joint positions (N, J, 3) [m], world, before any simulation.

    Capsule surface distances (:func:`~remos_sim.capsules.body_capsules`) between each person's hand
    capsules (palm, fingers, wrist) and every capsule of the other: an overlap (distance <= 0) is a
    touch (what MuJoCo would give a contact), palm and finger capsules within ``near_margin`` are
    near contacts (the tracker's near-contact rule; a wrist only counts where it overlaps).
    """
    cfg = config or FidelityConfig()
    x = [np.asarray(p, np.float64) for p in (actor, reactor)]
    if x[0].shape != x[1].shape or x[0].ndim != 3 or x[0].shape[1:] != (skeleton.num_joints, 3):
        raise InputError(f"actor and reactor must both be (N, {skeleton.num_joints}, 3), got "
                         f"{x[0].shape} and {x[1].shape}")
    caps = body_capsules(skeleton)
    names = np.asarray(caps.names)
    hands = {n for s in SIDES for n in _side_capsules(s, caps.names, caps.part, wrist=True)}
    fingers = {n for s in SIDES for n in _side_capsules(s, caps.names, caps.part, wrist=False)}
    h_idx = np.asarray([i for i, n in enumerate(caps.names) if n in hands])
    may_near = np.isin(names[h_idx], sorted(fingers))
    frames, p1, p2, near = [], [], [], []
    for i, who in enumerate(PERSONS):
        gap = caps.surface_distance(x[i], x[1 - i], h_idx)  # (N, H, C)
        is_touch = gap <= 0.0
        is_near = ~is_touch & (gap < cfg.near_margin) & may_near[None, :, None]
        n, h, c = np.nonzero(is_touch | is_near)
        frames.append(n)
        p1.append(np.char.add(f"{who}:", names[h_idx][h]))
        p2.append(np.char.add(f"{PERSONS[1 - i]}:", names[c]))
        near.append(is_near[n, h, c])
    return Touches(np.concatenate(frames).astype(np.int64), np.concatenate(p1).astype(str),
                   np.concatenate(p2).astype(str), np.concatenate(near).astype(bool))
