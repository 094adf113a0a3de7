"""Nearest-neighbour reactors: the training reactor whose actor moved most like the given actor.

A reference for what the training data itself says about a reactor, given only the actor (no model):
the reactors of the `k` training windows whose actors are nearest form an empirical sample of the
data's conditional distribution, and their mean its conditional mean. On a real actor, a model that
samples the data's conditional faithfully scores about what a retrieved reactor scores; a reactor
nearer than that comes from predicting toward the mean, not from sampling.

The canonical frame of a window of N frames: the actor's root at its first frame, dropped to the floor,
is the origin, and the actor's facing at that frame (:func:`remos_sim.motion.normalize.facing_yaw`) is
+X. The distance of two actors: the mean Euclidean distance [m] of their joints (those of the bank's
skeleton: the 22 body joints for a body-only actor) over the N frames, each in its canonical frame.
Positions are world joints [m], Z up, (N, J, 3) per person.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable

import numpy as np

from remos_sim.errors import InputError
from remos_sim.motion.clip import PairClip
from remos_sim.motion.normalize import facing_yaw, rotate_z
from remos_sim.skeleton import Skeleton

__all__ = ["MotionBank", "canonical_frame"]

_CHUNK = 2048  # windows compared at a time


def canonical_frame(actor_w: np.ndarray, skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """(..., 3) origin [m] and (...,) yaw [rad] of the canonical frame of (..., N, J, 3) actor windows."""
    a = np.asarray(actor_w, np.float64)
    origin = a[..., 0, 0, :].copy()
    origin[..., 2] = 0.0
    return origin, facing_yaw(a[..., :1, :, :], skeleton)


def _to_canonical(x_w: np.ndarray, origin: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    return rotate_z(x_w - origin[..., None, None, :], -yaw)


@dataclasses.dataclass(frozen=True)
class MotionBank:
    """Training windows of N frames in their canonical frames.

    Attributes:
      actor_c: (M, N, J, 3) [m] the actors of M windows, each in its canonical frame.
      reactor_c: (M, N, J, 3) [m] their reactors, in the same frames.
      families: (M,) the family of each window's clip (``meta["family"]``, "" where none).
      skeleton: the skeleton of the J joints kept (the windows' joints in its order).
    """

    actor_c: np.ndarray
    reactor_c: np.ndarray
    families: np.ndarray
    skeleton: Skeleton

    @classmethod
    def from_clips(cls, clips: Iterable[PairClip], skeleton: Skeleton, num_frames: int, *, stride: int = 5,
                   swap: bool = True) -> MotionBank:
        """Every window of `num_frames` frames (starts `stride` apart) of `clips` with a reactor, on the joints
        of `skeleton` (taken by name); with `swap`, each window a second time with the roles exchanged (a
        person is an actor as often as a reactor).

        Raises:
          InputError: no clip is `num_frames` long or longer, or a clip lacks a joint of `skeleton`.
        """
        if num_frames < 1 or stride < 1:
            raise InputError(f"num_frames and stride must be >= 1, got {num_frames} and {stride}")
        actors, reactors, families = [], [], []
        for clip in clips:
            if clip.reactor is None or clip.num_frames < num_frames:
                continue
            names = clip.skeleton.joint_names
            missing = [n for n in skeleton.joint_names if n not in names]
            if missing:
                raise InputError(f"a training clip has no joint {missing[0]!r}")
            keep = [names.index(n) for n in skeleton.joint_names]
            a, r = clip.actor[:, keep], clip.reactor[:, keep]
            family = str(clip.meta.get("family", ""))
            for s in range(0, clip.num_frames - num_frames + 1, stride):
                pairs = ((a, r), (r, a)) if swap else ((a, r),)
                for x, y in pairs:
                    actors.append(x[s: s + num_frames])
                    reactors.append(y[s: s + num_frames])
                    families.append(family)
        if not actors:
            raise InputError(f"no training clip with a reactor is {num_frames} frames long or longer")
        A = np.stack(actors).astype(np.float64)
        origin, yaw = canonical_frame(A, skeleton)
        R = np.stack(reactors).astype(np.float64)
        return cls(actor_c=_to_canonical(A, origin, yaw).astype(np.float32),
                   reactor_c=_to_canonical(R, origin, yaw).astype(np.float32),
                   families=np.asarray(families), skeleton=skeleton)

    @property
    def num_frames(self) -> int:
        return self.actor_c.shape[1]

    def distances(self, actor_w: np.ndarray) -> np.ndarray:
        """(M,) [m] the distance of every window's actor from the (N, J, 3) actor (on the bank's skeleton)."""
        a = np.asarray(actor_w, np.float64)
        if a.shape != self.actor_c.shape[1:]:
            raise InputError(f"the bank holds windows of {self.actor_c.shape[1:3]} frames x joints, got an actor "
                             f"of {a.shape[:2]}")
        origin, yaw = canonical_frame(a, self.skeleton)
        a_c = _to_canonical(a, origin, yaw).astype(self.actor_c.dtype)  # no float64 copy of the bank
        out = np.empty(len(self.actor_c), np.float64)
        for i in range(0, len(out), _CHUNK):  # bounded temporaries however large the bank
            out[i: i + _CHUNK] = np.sqrt(((self.actor_c[i: i + _CHUNK] - a_c) ** 2).sum(-1)).mean((1, 2))
        return out

    def nearest(self, actor_w: np.ndarray, k: int, *, family: str | None = None) -> np.ndarray:
        """(k,) indices of the k nearest windows, nearest first (of one `family` only where given)."""
        d = self.distances(actor_w)
        if family is not None:
            d = np.where(self.families == family, d, np.inf)
        k = min(k, int(np.isfinite(d).sum()))
        if k < 1:
            raise InputError(f"the bank holds no window of the family {family!r}")
        idx = np.argpartition(d, k - 1)[:k]
        return idx[np.argsort(d[idx], kind="stable")]

    def reactor(self, actor_w: np.ndarray, indices: np.ndarray) -> np.ndarray:
        """(N, J, 3) world reactor [m]: the mean of the windows' reactors at `indices`, carried from their
        canonical frame into the actor's (one index: that window's reactor)."""
        origin, yaw = canonical_frame(actor_w, self.skeleton)
        r_c = self.reactor_c[np.atleast_1d(indices)].astype(np.float64).mean(0)
        return (rotate_z(r_c, yaw) + origin).astype(np.float32)
