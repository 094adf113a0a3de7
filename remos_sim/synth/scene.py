"""A generated two-person scene: both persons, the contact plan, and the hand-closing pass.

Contact plan entries (``meta_json["contacts"]``, see docs/formats.md) name a hand of one person,
a part of the other (a group of capsules of :func:`remos_sim.capsules.body_capsules`), and the
frames ``[start, end)`` in which they touch.
"""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np

from remos_sim.capsules import CONTACT_PARTS, body_capsules, segment_distance
from remos_sim.skeleton import SMPLH52
from remos_sim.synth.fingers import contact_curl
from remos_sim.synth.person import FINGER_IDX, SIDES, Person


@cache
def part_capsules(part: str) -> np.ndarray:
    """(C_p,) capsule indices of contact part `part` in ``body_capsules(SMPLH52)``."""
    names = body_capsules(SMPLH52).names
    return np.asarray([names.index(n) for n in CONTACT_PARTS[part]], dtype=np.int64)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Contact:
    """One planned contact: `hand` of `who` touches `part` of the other person on frames [start, end).

    `curl` is the finger curl the hand closes to (stopped where the fingers meet the partner):
    about 0.85 for a grasp, 0 for a flat palm.
    """

    who: str  # "actor" or "reactor"
    hand: str  # "left_hand" / "right_hand"
    part: str  # a key of CONTACT_PARTS, of the other person
    start: int
    end: int
    kind: str  # grasp, palm, block, push
    curl: float = 0.0

    def record(self) -> dict:
        other = "reactor" if self.who == "actor" else "actor"
        return {
            "hand": f"{self.who}:{self.hand}",
            "other": f"{other}:{self.part}",
            "start": int(self.start),
            "end": int(self.end),
            "kind": self.kind,
        }


@dataclasses.dataclass
class Scene:
    """What a family builds: both persons with arms posed, the contacts and finger-closing weights.

    `close` maps (who, side index) to (N,) weights in [0, 1] with which that hand's fingers go from
    the plan's curl toward its contact's curl (ramping in before the contact and out after it).
    """

    actor: Person
    reactor: Person
    contacts: list[Contact]
    close: dict
    params: dict

    def person(self, who: str) -> Person:
        return self.actor if who == "actor" else self.reactor


def capsule_segments(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body capsules of joints (..., 52, 3): start, end (..., C, 3) [m] and radii (C,)."""
    caps = body_capsules(SMPLH52)
    a, b = caps.segments(joints)
    return a, b, caps.radius


_BODY_CAPSULES = np.asarray([i for i, p in enumerate(body_capsules(SMPLH52).part) if p != "finger"], dtype=np.int64)
_NEAR = 0.12  # knuckles this near [m] the part it will touch has its fingers kept off it


def close_hands(scene: Scene, *, rounds: int = 2) -> None:
    """Curls each contacting hand's fingers toward its contact curl until they touch the partner.

    Fingers are posed from the plan first; then each contact hand's curl is the largest at or
    below its target that keeps every finger off the partner's capsules of the contacted part
    (fingers touch, never pass through). A second round repeats this against the partner's
    updated fingers (hand-in-hand grasps), never curling further than the first.
    """
    scene.actor.build_hands()
    scene.reactor.build_hands()
    by_hand: dict[tuple[str, int], list[Contact]] = {}
    for c in scene.contacts:
        if c.kind == "block":
            continue  # a fist is closed before it lands: its knuckles touch, its fingers stay curled
        by_hand.setdefault((c.who, SIDES.index(c.hand.split("_")[0])), []).append(c)
    for rnd in range(rounds):
        new = {}
        for (who, k), contacts in by_hand.items():
            p = scene.person(who)
            other = scene.reactor if who == "actor" else scene.actor
            w = scene.close.get((who, k), np.zeros(p.N))
            # Fingers keep off the partner's whole body, and off the fingers of a hand they touch.
            parts = sorted({c.part for c in contacts})
            idx = np.unique(np.concatenate([_BODY_CAPSULES, *[part_capsules(q) for q in parts]]))
            a, b, r = capsule_segments(other.joints)
            a, b, r = a[:, idx], b[:, idx], r[idx]
            # Closing frames, and any frame the hand is near the part (an approach, a release).
            # Knuckles (middle1) of the plan's pose: the fingers reach about a finger length past them.
            kn = p.joints[:, FINGER_IDX[k, 1, 0]]
            near = (segment_distance(kn[:, None], kn[:, None], a, b) - r).min(1) < _NEAR
            m = np.flatnonzero((w > 0) | near)
            if len(m) == 0:
                continue
            # The part of the partner this hand touches at each frame (nearest contact in time).
            mid = np.array([0.5 * (c.start + c.end) for c in contacts])
            which = np.abs(m[:, None] - mid[None, :]).argmin(1)
            target = np.array([c.curl for c in contacts])[which]
            wm = w[m, None]
            want = (1 - wm) * p.curl[m, k] + wm * target[:, None]
            wrists = p.joints[m, p_wrist(k)]
            c = contact_curl(wrists, p.hand_frame[m, k], p.body, want, p.spread[m, k], a[m], b[m], r)
            if rnd > 0:
                c = np.minimum(c, p.curl[m, k])
            new[(who, k)] = (m, c)
        for (who, k), (m, c) in new.items():
            scene.person(who).curl[m, k] = c
        scene.actor.build_hands()
        scene.reactor.build_hands()


def p_wrist(k: int) -> int:
    return SMPLH52.wrists[k]
