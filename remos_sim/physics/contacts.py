"""Contact statistics: which body parts of the two persons (and the ground) touch, how deep, how hard.

Parts are named ``actor:<capsule>``, ``reactor:<capsule>`` (capsule names of
:func:`remos_sim.capsules.body_capsules`; a foot's box sole counts as its foot capsule) or ``ground``.
A contact's normal points from part1 to part2; part1 is always the actor's where the actor is
involved, then the reactor's, and the ground comes last.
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

    Attributes:
      frame: (C,) int32 frame of each contact.
      part1, part2: (C,) part names (see the module doc).
      pos_w: (C, 3) contact point, world [m].
      normal_w: (C, 3) unit normal from part1 to part2, world.
      depth: (C,) penetration depth [m] (positive: overlap).
      force: (C,) normal force [N] (``mj_contactForce``).
    """

    frame: np.ndarray
    part1: np.ndarray
    part2: np.ndarray
    pos_w: np.ndarray
    normal_w: np.ndarray
    depth: np.ndarray
    force: np.ndarray

    def __len__(self) -> int:
        return len(self.frame)

    @classmethod
    def concat(cls, records: Sequence[ContactRecord]) -> ContactRecord:
        if not records:
            return empty_record()
        return cls(*(np.concatenate([getattr(r, f.name) for r in records])
                     for f in dataclasses.fields(cls)))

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
        }


def empty_record() -> ContactRecord:
    return ContactRecord(np.zeros(0, np.int32), np.zeros(0, "<U1"), np.zeros(0, "<U1"), np.zeros((0, 3)),
                         np.zeros((0, 3)), np.zeros(0), np.zeros(0))


class ContactReader:
    """Reads the contacts of a scene's ``MjData`` as part pairs (geom ids mapped once).

    Besides MuJoCo's contacts (overlaps, with their normal force), `near_pairs` are geom pairs whose
    surfaces count as touching up to `near_margin` [m] apart: a tracked hand sits a few mm off its
    target, so a touch of the input can leave a small gap in the simulation. Such near contacts are
    recorded with their negative depth (``-distance``, from ``mj_geomDistance``) and zero force; the
    simulation itself is not changed.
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

    def read(self, data, frame: int) -> ContactRecord:
        """The contacts between persons or a person and the ground in `data` now, and near contacts."""
        import mujoco

        ncon = data.ncon
        con = data.contact
        g = np.asarray(con.geom[:ncon]).reshape(-1, 2)
        p1, p2 = self.part[g[:, 0]], self.part[g[:, 1]]
        keep = np.flatnonzero((p1 != "") & (p2 != "") & (p1 != p2))
        frames = np.asarray(con.frame[:ncon]).reshape(-1, 9)
        pos = list(np.asarray(con.pos[:ncon]).reshape(-1, 3)[keep])
        depth = list(-np.asarray(con.dist[:ncon])[keep])
        normals, forces, a, b = [], [], [], []

        def add(pa: str, pb: str, n: np.ndarray, f: float) -> None:
            if _ORDER[pa.split(":")[0]] > _ORDER[pb.split(":")[0]]:
                pa, pb, n = pb, pa, -n
            normals.append(n)
            forces.append(f)
            a.append(pa)
            b.append(pb)

        for i in keep:
            mujoco.mj_contactForce(self.model, data, int(i), self._force)
            add(p1[i], p2[i], frames[i, :3].copy(), float(self._force[0]))
        if len(self.near_pairs):
            np_ = self.near_pairs
            xp = np.asarray(data.geom_xpos)
            close = np.linalg.norm(xp[np_[:, 0]] - xp[np_[:, 1]], axis=1) < self._near_reach  # bounding spheres
            touching = {(int(x), int(y)) for x, y in g} | {(int(y), int(x)) for x, y in g}
            for g1, g2 in np_[close]:
                if (int(g1), int(g2)) in touching:
                    continue
                dist = mujoco.mj_geomDistance(self.model, data, int(g1), int(g2), self.near_margin, self._fromto)
                if dist >= self.near_margin:
                    continue
                p, q = self._fromto[:3], self._fromto[3:]
                n = q - p
                nn = np.linalg.norm(n)
                add(self.part[g1], self.part[g2], n / nn if nn > 1e-12 else np.array([0.0, 0.0, 1.0]), 0.0)
                pos.append(0.5 * (p + q))
                depth.append(-dist)
        k = len(a)
        if k == 0:
            return empty_record()
        return ContactRecord(np.full(k, frame, np.int32), np.asarray(a, dtype=str), np.asarray(b, dtype=str),
                             np.asarray(pos, dtype=np.float64).reshape(k, 3), np.asarray(normals).reshape(k, 3),
                             np.asarray(depth, dtype=np.float64), np.asarray(forces, dtype=np.float64))


def is_hand_part(name: str, hand_names: set[str]) -> bool:
    """Whether part `name` (``actor:left_palm``) is a hand or finger capsule."""
    return ":" in name and name.split(":", 1)[1] in hand_names


def summarize_contacts(rec: ContactRecord, *, num_frames: int, hand_names: Sequence[str]) -> dict:
    """Summaries per part pair, per person pair class, and for the hands (JSON-ready).

    Returns a dict with ``pairs`` (per ``part1|part2``: frames, first/last frame, mean/max depth [mm],
    mean/max force [N]), ``person_contact_frames`` (frames where the persons touch), ``hands`` (frames
    and part pairs where a hand of one person touches the other person) and ``ground`` (mean
    ground-contact force per person [N]).
    """
    hands = set(hand_names)
    pairs: dict[str, dict] = {}
    key = np.char.add(np.char.add(rec.part1.astype(str), "|"), rec.part2.astype(str)) if len(rec) else np.zeros(0)
    for k in sorted(set(key.tolist())):
        sel = key == k
        fr = np.unique(rec.frame[sel])
        # per frame: deepest contact and summed normal force
        depth = np.array([rec.depth[sel & (rec.frame == f)].max() for f in fr])
        force = np.array([rec.force[sel & (rec.frame == f)].sum() for f in fr])
        pairs[k] = {
            "frames": int(len(fr)), "first_frame": int(fr[0]), "last_frame": int(fr[-1]),
            "depth_mean_mm": float(depth.mean() * 1000), "depth_max_mm": float(depth.max() * 1000),
            "force_mean_n": float(force.mean()), "force_max_n": float(force.max()),
        }  # fmt: skip
    person = (rec.part2 != "ground") if len(rec) else np.zeros(0, bool)
    person_frames = np.unique(rec.frame[person]) if len(rec) else np.zeros(0, int)
    hand_sel = np.array([person[i] and (is_hand_part(rec.part1[i], hands) or is_hand_part(rec.part2[i], hands))
                         for i in range(len(rec))], dtype=bool)
    hand_frames = np.unique(rec.frame[hand_sel]) if len(rec) else np.zeros(0, int)
    hand_pairs = sorted({f"{rec.part1[i]}|{rec.part2[i]}" for i in np.flatnonzero(hand_sel)})
    ground = {}
    for who in ("actor", "reactor"):
        sel = (rec.part2 == "ground") & np.char.startswith(rec.part1.astype(str), who + ":") if len(rec) else []
        ground[who] = {"force_mean_n": float(rec.force[sel].sum() / max(num_frames, 1)) if len(rec) else 0.0}
    return {
        "num_contacts": int(len(rec)),
        "pairs": pairs,
        "person_contact_frames": int(len(person_frames)),
        "person_contact_share": float(len(person_frames) / max(num_frames, 1)),
        "hands": {"frames": hand_frames.astype(int).tolist(), "num_frames": int(len(hand_frames)), "pairs": hand_pairs},
        "ground": ground,
    }
