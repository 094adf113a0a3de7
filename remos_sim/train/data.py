"""The training set as tensors of windows, with mirror/swap augmentation and a resumable batch order.

Windows are cut from the clips in the world frame and normalized per batch (Sec. 5.1, and turned to
the actor's facing with ``face``) after the augmentation, so a swapped pair is normalized about its
new actor. The batch of step k depends only
on (seed, k): the epoch's permutation comes from a generator seeded with (seed, epoch) and the
augmentation from one seeded with (seed, k). A resumed run therefore sees exactly the batches an
uninterrupted run sees, with no generator state to carry.

With a context (``context > 0``, nn.context) each batch also holds the actor's frames around every
window, cut from the clips (both persons, so a swapped pair gets its new actor's context), augmented with
the window and carried into its normalized frame.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import torch

from remos_sim.errors import InputError
from remos_sim.motion.augment import mirror_joints
from remos_sim.motion.clip import PairClip
from remos_sim.motion.dataset import make_windows
from remos_sim.motion.normalize import normalize
from remos_sim.nn.context import context_frames, context_in_window
from remos_sim.skeleton import Skeleton


@dataclasses.dataclass(frozen=True)
class Batch:
    """One batch in the normalized frame of Sec. 5.1.

    Attributes:
      actor_n, reactor_n: (B, N, J, 3) [m], actor root at the origin, fingers relative to the wrist.
      root_w: (B, N, 3) [m] the translation of each frame (see motion.normalize.Normalized).
      context_n: (B, C, J, 3) [m] the actor's context frames in the window's normalized frame, or None.
      context_inside: (B, C) bool, False where a context frame lies outside the clip, or None.
    """

    actor_n: torch.Tensor
    reactor_n: torch.Tensor
    root_w: torch.Tensor
    context_n: torch.Tensor | None = None
    context_inside: torch.Tensor | None = None

    def select(self, idx) -> Batch:
        """The rows `idx` of every field."""
        pick = lambda x: None if x is None else x[idx]  # noqa: E731
        return Batch(*(pick(getattr(self, f.name)) for f in dataclasses.fields(self)))

    def to(self, device) -> Batch:
        move = lambda x: None if x is None else x.to(device)  # noqa: E731
        return Batch(*(move(getattr(self, f.name)) for f in dataclasses.fields(self)))


def _seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1, dtype=np.uint64)[0] >> 1)


class WindowData:
    """All windows of a split (world frame) and the batch for each training step."""

    def __init__(self, clips: Sequence[PairClip], *, window: int, stride: int, mirror: bool = True,
                 swap: bool = True, face: bool = False, window_frame: bool = False, context: int = 0,
                 context_stride: int = 4) -> None:
        if not clips:
            raise InputError("the training set is empty")
        self.skeleton: Skeleton = clips[0].skeleton
        w = make_windows(clips, window, stride)
        self.actor_w = torch.from_numpy(w["actor"])  # (M, W, J, 3)
        self.reactor_w = torch.from_numpy(w["reactor"])
        self.context_idx = self.context_inside = None
        if context:  # all clips' frames end to end; (M, C) rows of them per window (frames, not copies)
            lengths = np.array([c.num_frames for c in clips], dtype=np.int64)
            offset = np.concatenate([[0], np.cumsum(lengths)[:-1]])
            self.frames_actor = torch.from_numpy(np.concatenate([c.actor for c in clips]).astype(np.float32))
            self.frames_reactor = torch.from_numpy(np.concatenate([c.reactor for c in clips]).astype(np.float32))
            f, inside = context_frames(w["start"], lengths[w["clip"]], window, context, context_stride)
            self.context_idx = torch.from_numpy(f + offset[w["clip"]][:, None])
            self.context_inside = torch.from_numpy(inside)
        self.window = window
        self.mirror = mirror
        self.swap = swap
        self.face = face
        self.window_frame = window_frame
        self._mirror_idx = torch.as_tensor(self.skeleton.mirror, dtype=torch.long)

    def __len__(self) -> int:
        return int(self.actor_w.shape[0])

    def steps_per_epoch(self, batch_size: int) -> int:
        return max(1, len(self) // batch_size)

    def indices(self, step: int, batch_size: int, seed: int) -> torch.Tensor:
        """(B,) window indices of `step`: the step's slice of its epoch's permutation."""
        spe = self.steps_per_epoch(batch_size)
        epoch, k = divmod(step, spe)
        g = torch.Generator().manual_seed(_seed(seed, 1, epoch))
        perm = torch.randperm(len(self), generator=g)
        if len(self) < batch_size:  # a tiny set: cycle through it
            perm = perm.repeat(-(-batch_size // len(self)))
        return perm[k * batch_size : (k + 1) * batch_size]

    def batch(self, step: int, batch_size: int, seed: int) -> Batch:
        """The augmented, normalized batch of training step `step` (deterministic in (seed, step))."""
        idx = self.indices(step, batch_size, seed)
        a, r = self.actor_w[idx].clone(), self.reactor_w[idx].clone()
        ca = cr = None
        if self.context_idx is not None:
            ca, cr = self.frames_actor[self.context_idx[idx]], self.frames_reactor[self.context_idx[idx]]
        g = torch.Generator().manual_seed(_seed(seed, 2, step))
        u = torch.rand(2, len(idx), generator=g)
        if self.swap:
            s = u[0] < 0.5
            a[s], r[s] = r[s].clone(), a[s].clone()
            if ca is not None:
                ca[s], cr[s] = cr[s].clone(), ca[s].clone()
        if self.mirror:
            m = u[1] < 0.5
            a[m] = mirror_joints(a[m], self.skeleton)
            r[m] = mirror_joints(r[m], self.skeleton)
            if ca is not None:
                ca[m] = mirror_joints(ca[m], self.skeleton)
        return self._normalized(a, r, ca, None if ca is None else self.context_inside[idx])

    def _normalized(self, a, r, context_w, inside) -> Batch:
        n = normalize(a, r, self.skeleton, face=self.face, window_frame=self.window_frame)
        ctx = None if context_w is None else context_in_window(context_w, n, self.skeleton)
        return Batch(actor_n=n.actor, reactor_n=n.reactor, root_w=n.root_w, context_n=ctx, context_inside=inside)

    def all_normalized(self) -> Batch:
        """Every window, not augmented (for standardization statistics and validation)."""
        ctx = None if self.context_idx is None else self.frames_actor[self.context_idx]
        return self._normalized(self.actor_w, self.reactor_w, ctx, self.context_inside)


def standardization(data: WindowData, *, chunk: int = 2048) -> tuple[torch.Tensor, torch.Tensor]:
    """(J, 3) mean and std [m] of the normalized reactor over all windows and their mirror images.

    The mirror images are included because training mirrors half the batches; swap augmentation
    makes the reactor's statistics those of both persons, so the actor's windows are included too
    when swapping is on. Two passes in float64 over chunks of windows (memory stays small).
    """
    sk = data.skeleton

    def variants():
        for i in range(0, len(data), chunk):
            a, r = data.actor_w[i : i + chunk], data.reactor_w[i : i + chunk]
            pairs = [(a, r), (r, a)] if data.swap else [(a, r)]
            if data.mirror:  # in the world frame, as in training (a mirrored pair faces its own way)
                pairs += [(mirror_joints(p, sk), mirror_joints(q, sk)) for p, q in list(pairs)]
            for p, q in pairs:
                n = normalize(p, q, sk, face=data.face, window_frame=data.window_frame)
                yield n.reactor.double().reshape(-1, sk.num_joints, 3)

    n, total = 0, torch.zeros(sk.num_joints, 3, dtype=torch.float64)
    for x in variants():
        n += x.shape[0]
        total += x.sum(0)
    mean = total / n
    sq = torch.zeros_like(mean)
    for x in variants():
        sq += ((x - mean) ** 2).sum(0)
    return mean.float(), (sq / max(1, n - 1)).sqrt().float()
