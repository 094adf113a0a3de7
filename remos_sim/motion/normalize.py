"""The paper's normalization (Sec. 5.1) and its exact inverse.

Both persons are translated together so that the actor's root is at the origin at every frame; each
person's finger joints are then expressed relative to that person's own wrist. No rotation is
applied. Works on numpy arrays and torch tensors alike (anything with ``[..., idx, :]`` indexing),
so samplers can map their estimates back to the world frame inside the graph.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from remos_sim.skeleton import Skeleton


@dataclasses.dataclass(frozen=True)
class Normalized:
    """A normalized pair.

    Attributes:
      actor, reactor: (..., N, J, 3) joints relative to the actor's root [m]; finger joints relative to
        their own wrist. `reactor` may be None for an actor-only clip.
      root_w: (..., N, 3) the actor's root in the world frame [m], to undo the translation.
    """

    actor: Any
    reactor: Any
    root_w: Any


def _clone(x: Any) -> Any:
    return x.clone() if hasattr(x, "clone") else x.copy()


def fingers_to_wrist(x: Any, skeleton: Skeleton) -> Any:
    """(..., J, 3) joints with finger joints made relative to their wrist (a copy)."""
    if not skeleton.has_hands:
        return x
    out = _clone(x)
    out[..., skeleton.hand_indices, :] = x[..., skeleton.hand_indices, :] - x[..., skeleton.hand_wrist, :]
    return out


def fingers_from_wrist(x: Any, skeleton: Skeleton) -> Any:
    """The inverse of :func:`fingers_to_wrist` (wrists are body joints, so they are unchanged)."""
    if not skeleton.has_hands:
        return x
    out = _clone(x)
    out[..., skeleton.hand_indices, :] = x[..., skeleton.hand_indices, :] + x[..., skeleton.hand_wrist, :]
    return out


def normalize(actor_w: Any, reactor_w: Any, skeleton: Skeleton) -> Normalized:
    """Sec. 5.1: (..., N, J, 3) world joints of both persons to the normalized pair.

    `reactor_w` may be None (actor only).
    """
    root_w = actor_w[..., 0:1, :]  # (..., N, 1, 3): the root is joint 0
    actor = fingers_to_wrist(actor_w - root_w, skeleton)
    reactor = None if reactor_w is None else fingers_to_wrist(reactor_w - root_w, skeleton)
    return Normalized(actor=actor, reactor=reactor, root_w=root_w[..., 0, :])


def denormalize(x: Any, root_w: Any, skeleton: Skeleton) -> Any:
    """One normalized person (..., N, J, 3) back to world joints, given the actor's root (..., N, 3)."""
    return fingers_from_wrist(x, skeleton) + root_w[..., None, :]
