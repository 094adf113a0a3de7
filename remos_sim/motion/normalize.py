"""The paper's normalization (Sec. 5.1) and its exact inverse.

Both persons are translated together so that the actor's root is at the origin at every frame; each
person's finger joints are then expressed relative to that person's own wrist. That is the paper's
normalization, and all of it with ``face=False``.

With ``face=True`` (an addition to the paper, the default of new checkpoints) both persons are first
turned together about the world Z axis, once per window, so that the actor's mean facing direction
over the window is +X. The paper's capture data all face one way; the synthetic generator and real
data sets place pairs at any heading, and without the turn the model must also learn where "in front
of the actor" is. The turn is rigid and the same for every frame of the window, so velocities,
heights and contacts are unchanged.

With ``window_frame=True`` (also an addition) the translation is one for the whole window instead of
one per frame: the actor's root at the window's first frame, on the floor (its height kept). The
paper's per-frame translation pins the actor's root to the origin, so the actor's own trajectory is
invisible and a reactor standing still moves backwards by the actor's velocity, which the model must
guess from the pose (an approach, a walk side by side). In the window's frame both persons keep their
trajectories and heights above the floor. Works on numpy arrays and torch tensors alike (anything with
``[..., idx, :]`` indexing), so samplers can map their estimates back to the world frame inside the
graph.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from remos_sim.skeleton import Skeleton


@dataclasses.dataclass(frozen=True)
class Normalized:
    """A normalized pair.

    Attributes:
      actor, reactor: (..., N, J, 3) joints relative to the actor's root [m]; finger joints relative to
        their own wrist. `reactor` may be None for an actor-only clip.
      root_w: (..., N, 3) [m] the translation of each frame, to undo it: the actor's root (or, for a
        window frame, its root at the first frame on the floor, the same for every frame); in the world
        frame, or with `yaw` set, in the world frame turned by -yaw about Z (floor still at z = 0).
      yaw: (...,) [rad] the actor's mean facing direction about world Z (0 = facing +X), or None
        when the pair was not turned.
    """

    actor: Any
    reactor: Any
    root_w: Any
    yaw: Any = None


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


def hip_joints(skeleton: Skeleton) -> tuple[int, int]:
    """(left, right) hip joints: the grandparents of the ankles (ankle <- knee <- hip)."""
    left, right = (skeleton.parents[skeleton.parents[k]] for k in skeleton.ankles)
    return left, right


def facing_yaw(actor_w: Any, skeleton: Skeleton) -> Any:
    """(...,) [rad] the mean facing direction about world Z of (..., N, J, 3) joints (0 = facing +X).

    From the hip line averaged over the N frames: forward = side x up, side from the right hip to the
    left one.
    """
    left, right = hip_joints(skeleton)
    return hip_line_yaw((actor_w[..., left, :] - actor_w[..., right, :]).mean(-2))


def heading_axes(x_w: np.ndarray, skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """(left, forward), each (..., 3): the horizontal unit axes of each frame of (..., J, 3) joints [m]
    toward the person's left (the hip line from the right hip to the left one, flattened) and its facing
    (left x up, as :func:`hip_line_yaw` faces)."""
    left_hip, right_hip = hip_joints(skeleton)
    side = np.array(x_w[..., left_hip, :] - x_w[..., right_hip, :], dtype=np.float64)
    side[..., 2] = 0.0
    side /= np.maximum(np.linalg.norm(side, axis=-1, keepdims=True), 1e-9)
    return side, np.cross(side, [0.0, 0.0, 1.0])


def smoothed_heading(x_w: np.ndarray, skeleton: Skeleton, half_window: int) -> np.ndarray:
    """(N,) [rad] each frame's facing about world Z of (N, J, 3) joints (0 = facing +X): the hip line averaged
    over the frames within `half_window` of it (fewer at the clip's ends), so the gait's hip swing (about 10
    degrees each way) does not turn it."""
    left, right = hip_joints(skeleton)
    side = np.asarray(x_w, np.float64)[:, left] - np.asarray(x_w, np.float64)[:, right]  # (N, 3)
    c = np.concatenate([np.zeros((1, 3)), np.cumsum(side, axis=0)])
    n = np.arange(len(side))
    lo, hi = np.maximum(n - half_window, 0), np.minimum(n + half_window + 1, len(side))
    return hip_line_yaw(c[hi] - c[lo])


def hip_line_yaw(side: Any) -> Any:
    """(...,) [rad] the facing about world Z of a person whose hip line, from the right hip to the left one,
    is `side` (..., 3) (0 = facing +X): forward = side x up = (side_y, -side_x, 0)."""
    if hasattr(side, "atan2"):
        return (-side[..., 0]).atan2(side[..., 1])
    return np.arctan2(-side[..., 0], side[..., 1])


def rotate_z(x: Any, yaw: Any) -> Any:
    """(..., N, J, 3) points turned by (...,) `yaw` [rad] about the world Z axis (a copy)."""
    if hasattr(yaw, "cos"):
        c, s = yaw.cos()[..., None, None], yaw.sin()[..., None, None]
    else:
        c, s = np.cos(yaw)[..., None, None], np.sin(yaw)[..., None, None]
    out = _clone(x)
    out[..., 0] = c * x[..., 0] - s * x[..., 1]
    out[..., 1] = s * x[..., 0] + c * x[..., 1]
    return out


def normalize(actor_w: Any, reactor_w: Any, skeleton: Skeleton, *, face: bool = False,
              window_frame: bool = False) -> Normalized:
    """Sec. 5.1: (..., N, J, 3) world joints of both persons to the normalized pair.

    `reactor_w` may be None (actor only). `face` first turns the pair so the actor faces +X;
    `window_frame` translates every frame by the actor's root at the first frame, on the floor.
    """
    yaw = facing_yaw(actor_w, skeleton) if face else None
    if face:
        actor_w = rotate_z(actor_w, -yaw)
    root_w = actor_w[..., 0, :]  # (..., N, 3): the root is joint 0
    if window_frame:
        origin = _clone(root_w[..., :1, :])  # (..., 1, 3)
        origin[..., 2] = 0.0
        root_w = 0.0 * root_w + origin  # (..., N, 3), every frame the same
    norm = Normalized(actor=fingers_to_wrist(actor_w - root_w[..., None, :], skeleton), reactor=None,
                      root_w=root_w, yaw=yaw)
    if reactor_w is None:
        return norm
    return dataclasses.replace(norm, reactor=to_normalized(reactor_w, norm, skeleton))


def to_normalized(x_w: Any, norm: Normalized, skeleton: Skeleton) -> Any:
    """Another person's (..., N, J, 3) world joints in the normalized frame of `norm`."""
    if norm.yaw is not None:
        x_w = rotate_z(x_w, -norm.yaw)
    return fingers_to_wrist(x_w - norm.root_w[..., None, :], skeleton)


def denormalize(x: Any, root_w: Any, skeleton: Skeleton, yaw: Any = None) -> Any:
    """One normalized person (..., N, J, 3) back to world joints, given the actor's root (..., N, 3)
    and, for a turned pair, its (...,) `yaw` [rad] (see :class:`Normalized`)."""
    x_w = fingers_from_wrist(x, skeleton) + root_w[..., None, :]
    return x_w if yaw is None else rotate_z(x_w, yaw)
