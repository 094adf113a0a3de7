"""Binary hand-interaction masks (Sec. 3.2, Eq. 4).

A wrist interacts at a frame when it is within `threshold` of the nearest body joint of the other
person. The per-wrist mask expands to the finger joints of that hand (the (N, J_H) masks of Eq. 7).
Works on numpy arrays and torch tensors alike.
"""

from __future__ import annotations

from typing import Any

from remos_sim.skeleton import Skeleton

DEFAULT_THRESHOLD = 0.25  # [m] wrist centre to the other's nearest joint centre; see hand_interaction


def _amin(x: Any, axis: int) -> Any:
    return x.amin(dim=axis) if hasattr(x, "amin") else x.min(axis=axis)


def wrist_distances(person: Any, other: Any, skeleton: Skeleton) -> Any:
    """(..., N, 2) distance [m] of the person's (left, right) wrist to the other's nearest body joint.

    Args:
      person, other: (..., N, J, 3) joint positions in a common frame [m].
    """
    wrists = person[..., list(skeleton.wrists), :]  # (..., N, 2, 3)
    body = other[..., skeleton.body_indices, :]  # (..., N, J_B, 3)
    d2 = ((wrists[..., :, None, :] - body[..., None, :, :]) ** 2).sum(-1)  # (..., N, 2, J_B)
    return _amin(d2, -1) ** 0.5


def hand_interaction(person: Any, other: Any, skeleton: Skeleton, threshold: float = DEFAULT_THRESHOLD) -> Any:
    """(..., N, 2) bool: whether the person's (left, right) hand interacts with the other person.

    The default threshold, 0.25 m between joint centres, covers a hand on the partner's hand, arm,
    shoulder or chest (wrist to the touched joint plus the body part's radius and the palm).
    """
    return wrist_distances(person, other, skeleton) < threshold


def finger_mask(hands: Any, skeleton: Skeleton) -> Any:
    """(..., N, J_H) per-finger-joint mask from the (..., N, 2) per-hand mask."""
    return hands[..., skeleton.hand_side]
