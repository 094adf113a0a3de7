"""Two trivial reactors to compare the model with (the "must beat" rows of the results table).

- ``mean_pose``: the reactor holds the training set's mean pose relative to the actor (Sec. 5.1's
  per-frame translation, fingers relative to the wrist, the pair turned so that the actor faces +X),
  carried along with the actor's root and facing. It uses nothing of the test reactor, and nothing of
  the model (whose normalized frame may differ).
- ``mirrored_actor``: the actor's motion reflected, at each frame, in the vertical plane half-way
  between the actor's root and a reactor root, with left and right joints exchanged (a mirror
  image facing the actor). Two variants of the reactor root: the ground-truth trajectory ("oracle
  place", an advantage the model does not have), or the training set's mean reactor place in the
  actor's heading frame (``mean_place``, which uses nothing of the test reactor).

Both fair baselines take their statistics from the training split: :func:`training_means`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from remos_sim.motion.normalize import denormalize, facing_yaw, hip_joints, normalize, rotate_z
from remos_sim.skeleton import Skeleton


@dataclasses.dataclass(frozen=True)
class TrainingMeans:
    """What the fair baselines take from the training set.

    Attributes:
      pose_n: (J, 3) [m] the mean reactor pose relative to the actor's root, in the actor's facing frame
        (``normalize(..., face=True)``: fingers relative to their wrist).
      place: (2,) [m] the mean reactor root offset in the actor's (forward, side) frame (:func:`mean_place`).
    """

    pose_n: np.ndarray
    place: np.ndarray


def training_means(clips) -> TrainingMeans:
    """The baselines' statistics of (training) pair clips, every frame weighing the same."""
    total, frames = 0.0, 0
    for c in clips:
        r = normalize(c.actor.astype(np.float64), c.reactor.astype(np.float64), c.skeleton, face=True).reactor
        total, frames = total + r.sum(0), frames + len(r)
    return TrainingMeans(pose_n=total / frames, place=mean_place(clips))


def mean_pose(actor_w: np.ndarray, mean_n: np.ndarray, skeleton: Skeleton, *, face: bool = False) -> np.ndarray:
    """(N, J, 3) world reactor [m]: the (J, 3) normalized mean pose placed on the actor's root (N, J, 3);
    `face`: the mean pose is in the actor's facing frame (see motion.normalize)."""
    a = np.asarray(actor_w, np.float64)
    x = np.broadcast_to(np.asarray(mean_n, np.float64), a.shape).copy()
    if not face:
        return denormalize(x, a[:, 0, :], skeleton).astype(np.float32)
    yaw = facing_yaw(a, skeleton)
    return denormalize(x, rotate_z(a, -yaw)[:, 0, :], skeleton, yaw).astype(np.float32)


def mirrored_actor(actor_w: np.ndarray, reactor_root_w: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """(N, J, 3) world reactor [m]: the actor (N, J, 3) mirrored onto the reactor's root (N, 3)."""
    a = np.asarray(actor_w, np.float64)
    d = np.asarray(reactor_root_w, np.float64) - a[:, 0, :]
    d[:, 2] = 0.0
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    n = np.where(norm > 1e-6, d / np.maximum(norm, 1e-12), np.array([1.0, 0.0, 0.0]))  # (N, 3) unit
    mid = a[:, 0, :] + 0.5 * d  # (N, 3) a point on the mirror plane
    s = ((a - mid[:, None, :]) * n[:, None, :]).sum(-1, keepdims=True)  # signed distance to the plane
    reflected = a - 2.0 * s * n[:, None, :]
    return reflected[:, list(skeleton.mirror), :].astype(np.float32)


def heading(actor_w: np.ndarray, skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) unit horizontal forward and side vectors of a person (N, J, 3), from the hip line.

    Side points from the right hip to the left one.
    """
    a = np.asarray(actor_w, np.float64)
    lh, rh = hip_joints(skeleton)
    side = a[:, lh] - a[:, rh]
    side[:, 2] = 0.0
    side /= np.maximum(np.linalg.norm(side, axis=-1, keepdims=True), 1e-9)
    fwd = np.cross(np.array([0.0, 0.0, 1.0]), side)
    return fwd, side


def mean_place(clips) -> np.ndarray:
    """(2,) the mean reactor root offset [m] from the actor's root in the actor's (forward, side) frame."""
    offs = []
    for c in clips:
        fwd, side = heading(c.actor, c.skeleton)
        d = c.reactor[:, 0, :].astype(np.float64) - c.actor[:, 0, :]
        offs.append(np.stack([(d * fwd).sum(-1), (d * side).sum(-1)], -1))
    return np.concatenate(offs).mean(0)


def place_root(actor_w: np.ndarray, offset: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """(N, 3) a reactor root at the (forward, side) `offset` [m] from the actor's root (actor's height)."""
    fwd, side = heading(actor_w, skeleton)
    return np.asarray(actor_w, np.float64)[:, 0, :] + offset[0] * fwd + offset[1] * side
