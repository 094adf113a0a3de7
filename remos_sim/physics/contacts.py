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
    """Reads the contacts of a scene's ``MjData`` as part pairs (geom ids mapped once)."""

    def __init__(self, model, geom_parts: dict[int, str], geom_kind: dict[int, str]) -> None:
        """`geom_parts`: geom id -> part name; `geom_kind`: geom id -> capsule part (torso, hand, ...)."""
        self.model = model
        n = model.ngeom
        self.part = np.array([geom_parts.get(g, "") for g in range(n)], dtype=object)
        self.kind = np.array([geom_kind.get(g, "") for g in range(n)], dtype=object)
        self._force = np.zeros(6)

    def read(self, data, frame: int) -> ContactRecord:
        """The contacts between persons or a person and the ground in `data` now."""
        import mujoco

        ncon = data.ncon
        if ncon == 0:
            return empty_record()
        con = data.contact
        g = np.asarray(con.geom[:ncon])
        p1, p2 = self.part[g[:, 0]], self.part[g[:, 1]]
        keep = np.flatnonzero((p1 != "") & (p2 != "") & (p1 != p2))
        if len(keep) == 0:
            return empty_record()
        frames = np.asarray(con.frame[:ncon])
        normals, forces, a, b = [], [], [], []
        for i in keep:
            n = frames[i, :3].copy()
            pa, pb = p1[i], p2[i]
            if _ORDER[pa.split(":")[0]] > _ORDER[pb.split(":")[0]]:
                pa, pb, n = pb, pa, -n
            mujoco.mj_contactForce(self.model, data, int(i), self._force)
            normals.append(n)
            forces.append(self._force[0])
            a.append(pa)
            b.append(pb)
        k = len(keep)
        return ContactRecord(np.full(k, frame, np.int32), np.asarray(a, dtype=str), np.asarray(b, dtype=str),
                             np.asarray(con.pos[:ncon])[keep].copy(), np.asarray(normals),
                             -np.asarray(con.dist[:ncon])[keep].copy(), np.asarray(forces))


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
