"""Contact statistics: which body parts of the two persons (and the ground) touch, how deep, how hard.

Parts are named ``actor:<capsule>``, ``reactor:<capsule>`` (capsule names of
:func:`remos_sim.capsules.body_capsules`; a foot's box sole counts as its foot capsule) or ``ground``.
A contact's normal points from part1 to part2; part1 is always the actor's where the actor is
involved, then the reactor's, and the ground comes last. MuJoCo's own contacts and near contacts
(a hand within the near margin, no force) are told apart by :attr:`ContactRecord.near` everywhere.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

HAND_PARTS = ("hand", "finger")
_ORDER = {"actor": 0, "reactor": 1, "ground": 2}


@dataclasses.dataclass(frozen=True, eq=False)
class ContactRecord:
    """Contacts of a clip, sorted by frame.

    Two kinds of contact are kept apart by `near`: MuJoCo's own contacts (``near`` False; the geoms
    overlap, depth >= 0, and the solver gives them a normal force) and near contacts (``near`` True:
    a hand or finger capsule within the near margin of the other person, recorded for the statistics
    only, with the negative depth ``-distance`` and zero force; see :class:`ContactReader`).

    Attributes:
      frame: (C,) int32 frame of each contact.
      part1, part2: (C,) part names (see the module doc).
      pos_w: (C, 3) contact point, world [m].
      normal_w: (C, 3) unit normal from part1 to part2, world.
      depth: (C,) penetration depth [m] (positive: overlap; a near contact: minus the gap).
      force: (C,) normal force [N], the mean over the frame's physics substeps (``mj_contactForce``):
        a geom pair's recorded contacts share its substep-mean total normal force in proportion to
        their forces in the substep they come from (equally where those are all 0), so a frame's sum
        over a pair is the substep mean of that pair's total.
      force_max: (C,) the largest total normal force of the contact's geom pair in one substep of the
        frame, shared the same way [N].
      near: (C,) bool, True for a near contact.
    """

    frame: np.ndarray
    part1: np.ndarray
    part2: np.ndarray
    pos_w: np.ndarray
    normal_w: np.ndarray
    depth: np.ndarray
    force: np.ndarray
    force_max: np.ndarray
    near: np.ndarray

    def __len__(self) -> int:
        return len(self.frame)

    @classmethod
    def concat(cls, records: Sequence[ContactRecord]) -> ContactRecord:
        if not records:
            return empty_record()
        return cls(*(np.concatenate([getattr(r, f.name) for r in records])
                     for f in dataclasses.fields(cls)))

    def select(self, mask: np.ndarray) -> ContactRecord:
        """The contacts where the (C,) bool `mask` holds."""
        return ContactRecord(*(getattr(self, f.name)[mask] for f in dataclasses.fields(self)))

    def arrays(self) -> dict[str, np.ndarray]:
        """The SIM.npz keys (docs/formats.md)."""
        return {
            "contact_frame": self.frame.astype(np.int32),
            "contact_part1": self.part1.astype(str),
            "contact_part2": self.part2.astype(str),
            "contact_pos": self.pos_w.astype(np.float32),
            "contact_normal": self.normal_w.astype(np.float32),
            "contact_depth": self.depth.astype(np.float32),
            "contact_force": self.force.astype(np.float32),
            "contact_force_max": self.force_max.astype(np.float32),
            "contact_near": self.near.astype(bool),
        }

    @classmethod
    def from_arrays(cls, arrays) -> ContactRecord:
        """The record of a SIM file's contact keys (a mapping such as an ``np.load`` result or a clip's
        extras). Files written before ``contact_near`` existed: a negative depth marks a near contact;
        before ``contact_force_max``: the force stands in for it."""
        if "contact_frame" not in arrays:
            return empty_record()
        depth = np.asarray(arrays["contact_depth"], np.float64)
        force = np.asarray(arrays["contact_force"], np.float64)
        near = np.asarray(arrays["contact_near"], bool) if "contact_near" in arrays else depth < 0
        fmax = np.asarray(arrays["contact_force_max"], np.float64) if "contact_force_max" in arrays else force
        return cls(np.asarray(arrays["contact_frame"], np.int32), np.asarray(arrays["contact_part1"]).astype(str),
                   np.asarray(arrays["contact_part2"]).astype(str),
                   np.asarray(arrays["contact_pos"], np.float64).reshape(-1, 3),
                   np.asarray(arrays["contact_normal"], np.float64).reshape(-1, 3), depth, force, fmax, near)


def empty_record() -> ContactRecord:
    return ContactRecord(np.zeros(0, np.int32), np.zeros(0, "<U1"), np.zeros(0, "<U1"), np.zeros((0, 3)),
                         np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, bool))


class _PairSteps:
    """One geom pair's MuJoCo contacts over the substeps of a frame."""

    __slots__ = ("force_sum", "force_max", "last")

    def __init__(self) -> None:
        self.force_sum = 0.0
        self.force_max = 0.0
        self.last: list[tuple[np.ndarray, np.ndarray, float, float]] = []  # (pos, normal lo -> hi, depth, force)


class ContactReader:
    """Reads the contacts of a scene's ``MjData`` as part pairs (geom ids mapped once).

    Per frame: call :meth:`accumulate` after every physics substep (``mj_step``), then :meth:`read`
    once. A geom pair's normal force is averaged over the frame's substeps (a pair absent in a
    substep adds 0 there) and its largest substep total is kept; its recorded contact points,
    normals and depths are those of the last substep in which the pair touched. :meth:`read` without
    an :meth:`accumulate` before it reads the current contacts alone (the first frame).

    Besides MuJoCo's contacts (overlaps, with their normal force), `near_pairs` are geom pairs whose
    surfaces count as near contacts up to `near_margin` [m] apart: a tracked hand sits a few mm off
    its target, so a touch of the input can leave a small gap in the simulation. Such near contacts
    are read at the end of the frame (for pairs without a MuJoCo contact in any of its substeps),
    flagged ``near``, with their negative depth (``-distance``, from ``mj_geomDistance``) and zero
    force; the simulation itself is not changed.
    """

    def __init__(self, model, geom_parts: dict[int, str], geom_kind: dict[int, str], *,
                 near_pairs: np.ndarray | None = None, near_margin: float = 0.0) -> None:
        """`geom_parts`: geom id -> part name; `geom_kind`: geom id -> capsule part (torso, hand, ...);
        `near_pairs`: (K, 2) geom id pairs checked for near contacts."""
        self.model = model
        n = model.ngeom
        self.part = np.array([geom_parts.get(g, "") for g in range(n)], dtype=object)
        self.kind = np.array([geom_kind.get(g, "") for g in range(n)], dtype=object)
        self._force = np.zeros(6)
        self._fromto = np.zeros(6)
        self.near_margin = float(near_margin)
        pairs = np.zeros((0, 2), np.int64) if near_pairs is None or near_margin <= 0 else np.asarray(near_pairs)
        self.near_pairs = pairs.astype(np.int64).reshape(-1, 2)
        self._near_reach = np.asarray(model.geom_rbound)[self.near_pairs].sum(axis=1) + self.near_margin
        self._pairs: dict[tuple[int, int], _PairSteps] = {}
        self._steps = 0

    def accumulate(self, data) -> None:
        """Adds the MuJoCo contacts of `data` now (after a substep) to the frame being read."""
        import mujoco

        self._steps += 1
        ncon = data.ncon
        if ncon == 0:
            return
        con = data.contact
        g = np.asarray(con.geom[:ncon]).reshape(-1, 2)
        p1, p2 = self.part[g[:, 0]], self.part[g[:, 1]]
        keep = np.flatnonzero((p1 != "") & (p2 != "") & (p1 != p2))
        if len(keep) == 0:
            return
        frames = np.asarray(con.frame[:ncon]).reshape(-1, 9)
        pos = np.asarray(con.pos[:ncon]).reshape(-1, 3)
        dist = np.asarray(con.dist[:ncon])
        step: dict[tuple[int, int], float] = {}
        seen: set[tuple[int, int]] = set()
        for i in keep:
            a, b = int(g[i, 0]), int(g[i, 1])
            n = frames[i, :3].copy()
            if a > b:
                a, b, n = b, a, -n
            key = (a, b)
            mujoco.mj_contactForce(self.model, data, int(i), self._force)
            f = float(self._force[0])
            step[key] = step.get(key, 0.0) + f
            acc = self._pairs.get(key)
            if acc is None:
                acc = self._pairs[key] = _PairSteps()
            if key not in seen:  # the first contact of this pair in this substep: replace the last points
                seen.add(key)
                acc.last = []
            acc.last.append((pos[i].copy(), n, float(-dist[i]), f))
        for key, f in step.items():
            acc = self._pairs[key]
            acc.force_sum += f
            acc.force_max = max(acc.force_max, f)

    def read(self, data, frame: int) -> ContactRecord:
        """The frame's contacts between persons or a person and the ground (see the class doc), and
        the near contacts of `data` now; starts the next frame afresh."""
        import mujoco

        if self._steps == 0:
            self.accumulate(data)
        steps = self._steps
        pos, depth, normals, forces, fmax, near, a, b = [], [], [], [], [], [], [], []

        def add(pa: str, pb: str, n: np.ndarray, p: np.ndarray, dep: float, f: float, fm: float, nr: bool) -> None:
            if _ORDER[pa.split(":")[0]] > _ORDER[pb.split(":")[0]]:
                pa, pb, n = pb, pa, -n
            a.append(pa)
            b.append(pb)
            normals.append(n)
            pos.append(p)
            depth.append(dep)
            forces.append(f)
            fmax.append(fm)
            near.append(nr)

        for (g1, g2), acc in self._pairs.items():
            last = np.array([c[3] for c in acc.last])
            share = last / last.sum() if last.sum() > 0 else np.full(len(last), 1.0 / len(last))
            for (p, n, dep, _), w in zip(acc.last, share, strict=True):
                add(self.part[g1], self.part[g2], n, p, dep, w * acc.force_sum / steps, w * acc.force_max, False)
        if len(self.near_pairs):
            np_ = self.near_pairs
            xp = np.asarray(data.geom_xpos)
            close = np.linalg.norm(xp[np_[:, 0]] - xp[np_[:, 1]], axis=1) < self._near_reach  # bounding spheres
            for g1, g2 in np_[close]:
                if (int(min(g1, g2)), int(max(g1, g2))) in self._pairs:  # a MuJoCo contact in this frame
                    continue
                dist = mujoco.mj_geomDistance(self.model, data, int(g1), int(g2), self.near_margin, self._fromto)
                if dist >= self.near_margin:
                    continue
                p, q = self._fromto[:3], self._fromto[3:]
                n = q - p
                nn = np.linalg.norm(n)
                add(self.part[g1], self.part[g2], n / nn if nn > 1e-12 else np.array([0.0, 0.0, 1.0]),
                    0.5 * (p + q), -dist, 0.0, 0.0, True)
        self._pairs = {}
        self._steps = 0
        k = len(a)
        if k == 0:
            return empty_record()
        return ContactRecord(np.full(k, frame, np.int32), np.asarray(a, dtype=str), np.asarray(b, dtype=str),
                             np.asarray(pos, dtype=np.float64).reshape(k, 3), np.asarray(normals).reshape(k, 3),
                             np.asarray(depth, dtype=np.float64), np.asarray(forces, dtype=np.float64),
                             np.asarray(fmax, dtype=np.float64), np.asarray(near, dtype=bool))


def is_hand_part(name: str, hand_names: set[str]) -> bool:
    """Whether part `name` (``actor:left_palm``) is a hand or finger capsule."""
    return ":" in name and name.split(":", 1)[1] in hand_names


def _pair_keys(rec: ContactRecord) -> np.ndarray:
    return np.char.add(np.char.add(rec.part1.astype(str), "|"), rec.part2.astype(str)) if len(rec) else np.zeros(0, str)


def _pair_table(rec: ContactRecord) -> dict[str, dict]:
    """Per ``part1|part2``: frames, first/last frame, per-frame deepest depth [mm] and summed force [N]."""
    pairs: dict[str, dict] = {}
    key = _pair_keys(rec)
    for k in sorted(set(key.tolist())):
        sel = key == k
        fr = np.unique(rec.frame[sel])
        # per frame: deepest contact, summed (substep-mean) normal force, summed substep-max force
        depth = np.array([rec.depth[sel & (rec.frame == f)].max() for f in fr])
        force = np.array([rec.force[sel & (rec.frame == f)].sum() for f in fr])
        fmax = np.array([rec.force_max[sel & (rec.frame == f)].sum() for f in fr])
        pairs[k] = {
            "frames": int(len(fr)), "first_frame": int(fr[0]), "last_frame": int(fr[-1]),
            "depth_mean_mm": float(depth.mean() * 1000), "depth_max_mm": float(depth.max() * 1000),
            "force_mean_n": float(force.mean()), "force_max_n": float(fmax.max()),
        }  # fmt: skip
    return pairs


def summarize_contacts(rec: ContactRecord, *, num_frames: int, hand_names: Sequence[str]) -> dict:
    """Summaries per part pair, for the persons, for the hands and the ground (JSON-ready), with MuJoCo's
    contacts and near contacts (:class:`ContactRecord` ``near``) kept apart.

    Returns a dict with
      - ``num_contacts`` (MuJoCo contacts), ``num_near_contacts``;
      - ``pairs``: per ``part1|part2`` with MuJoCo contacts: frames, first/last frame, mean/max depth
        [mm] (per frame the deepest), ``force_mean_n`` (per frame the summed substep-mean force, averaged
        over the pair's frames), ``force_max_n`` (the largest substep total) [N];
      - ``near``: ``{"pairs": ...}``, the same for near contacts (depths negative: minus the gap; no force);
      - ``person_contact_frames`` / ``_share``: frames in which the persons are in MuJoCo contact;
        ``person_near_frames`` / ``_share``: frames with a near contact of the persons and no MuJoCo
        contact of theirs (the two are disjoint; their sum is the frames within the near margin);
      - ``hands``: ``frames``/``num_frames``/``pairs`` where a hand or finger of one person is in MuJoCo
        contact with the other person, ``near_frames``/``num_near_frames``/``near_pairs`` where one is
        only near (disjoint from ``frames``);
      - ``ground``: mean ground-contact force per person [N] over all frames.
    """
    hands = set(hand_names)
    near = rec.near.astype(bool) if len(rec) else np.zeros(0, bool)
    person = (rec.part2 != "ground") if len(rec) else np.zeros(0, bool)
    hand_sel = np.array([person[i] and (is_hand_part(rec.part1[i], hands) or is_hand_part(rec.part2[i], hands))
                         for i in range(len(rec))], dtype=bool)
    n = max(num_frames, 1)

    def frames(sel: np.ndarray) -> np.ndarray:
        return np.unique(rec.frame[sel]).astype(int) if len(rec) else np.zeros(0, int)

    person_frames = frames(person & ~near)
    person_near = np.setdiff1d(frames(person & near), person_frames)
    hand_frames = frames(hand_sel & ~near)
    hand_near = np.setdiff1d(frames(hand_sel & near), hand_frames)
    keys = _pair_keys(rec)
    ground = {}
    for who in ("actor", "reactor"):
        sel = (rec.part2 == "ground") & np.char.startswith(rec.part1.astype(str), who + ":") if len(rec) else []
        ground[who] = {"force_mean_n": float(rec.force[sel].sum() / n) if len(rec) else 0.0}
    return {
        "num_contacts": int((~near).sum()),
        "num_near_contacts": int(near.sum()),
        "pairs": _pair_table(rec.select(~near)),
        "near": {"pairs": _pair_table(rec.select(near))},
        "person_contact_frames": int(len(person_frames)),
        "person_contact_share": float(len(person_frames) / n),
        "person_near_frames": int(len(person_near)),
        "person_near_share": float(len(person_near) / n),
        "hands": {"frames": hand_frames.tolist(), "num_frames": int(len(hand_frames)),
                  "pairs": sorted(set(keys[hand_sel & ~near].tolist())),
                  "near_frames": hand_near.tolist(), "num_near_frames": int(len(hand_near)),
                  "near_pairs": sorted(set(keys[hand_sel & near].tolist()))},
        "ground": ground,
    }
