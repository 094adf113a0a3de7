"""The actor's context around a window (not in the paper): a lower-rate stream of its frames before and after.

A window of W frames starting at clip frame s sees, with context C and stride k
(``ModelConfig.context``, ``context_stride``), the actor at the clip frames

    s - C, s - C + k, ..., s - k        (C // k frames before the window)
    s + W - 1 + k, ..., s + W - 1 + C   (C // k frames after it)

so the body stage sees W + 2 C frames of the actor's motion, the window itself at the full rate. Frames
outside the clip repeat its nearest frame and are flagged (``inside`` False). The context is carried into
the window's normalized frame by the same rigid move as the window (its translation at the window's first
frame and its turn), so it keeps where the actor comes from and goes to relative to the window.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from remos_sim.motion.normalize import Normalized, to_normalized
from remos_sim.skeleton import Skeleton


def context_offsets(window: int, context: int, stride: int) -> np.ndarray:
    """(C2,) int frames of the context relative to the window's first frame (C2 = 2 * (context // stride))."""
    k = np.arange(1, context // stride + 1) * stride
    return np.concatenate([-k[::-1], window - 1 + k]).astype(np.int64)


def context_frames(starts: Any, num_frames: Any, window: int, context: int, stride: int) -> tuple[np.ndarray,
                                                                                                  np.ndarray]:
    """Clip frames of the context of windows starting at `starts` (M,) in clips of `num_frames` (M,) or ().

    Returns:
      (frames, inside): (M, C2) int frames clamped into the clip, and (M, C2) bool, False where clamped.
    """
    starts = np.asarray(starts, dtype=np.int64)
    n = np.broadcast_to(np.asarray(num_frames, dtype=np.int64), starts.shape)
    f = starts[:, None] + context_offsets(window, context, stride)[None]
    inside = (f >= 0) & (f < n[:, None])
    return np.clip(f, 0, n[:, None] - 1), inside


def context_in_window(context_w: Any, norm: Normalized, skeleton: Skeleton) -> Any:
    """(..., C2, J, 3) world joints of the actor's context [m] in the normalized frame of its window `norm`
    ((..., N, ...) arrays): translated by the window's translation at its first frame, turned by its yaw."""
    first = Normalized(actor=None, reactor=None, root_w=norm.root_w[..., :1, :], yaw=norm.yaw)
    return to_normalized(context_w, first, skeleton)


def window_context(model: Any, actor_w: Any, start: int, norm: Normalized, part: Any) -> tuple[Any, Any]:
    """The context of one window for a model's body (or joint) stage.

    Args:
      model: a ReMoS (its config's window, context, context_stride; its standardization).
      actor_w: (N, J, 3) torch tensor, the whole clip's actor in the world frame [m].
      start: the window's first frame; norm: its normalization (``normalize`` of its W frames).
      part: the stage's joints (an index tensor or a slice).
    Returns:
      ((C2, J_part, 3) standardized context joints in the window's frame, (C2,) bool inside the clip).
    """
    import torch

    cfg = model.config
    idx, inside = context_frames([start], actor_w.shape[0], cfg.window, cfg.context, cfg.context_stride)
    ctx_n = context_in_window(actor_w[torch.as_tensor(idx[0], device=actor_w.device)], norm, model.skeleton)
    return model.standardize(ctx_n)[:, part], torch.as_tensor(inside[0], device=actor_w.device)
