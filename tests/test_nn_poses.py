"""Helpers for the model tests (no tests here): a stick figure on smplh52 and small checkpoints."""

from __future__ import annotations

import numpy as np

from remos_sim.skeleton import SMPLH52, Skeleton

# Offsets [m] from the parent in a T pose facing +y (x: the person's left), by joint name.
_OFFSETS = {
    "hip": (0.09, 0.0, -0.08), "spine1": (0.0, 0.0, 0.1), "knee": (0.0, 0.0, -0.4), "spine2": (0.0, 0.0, 0.12),
    "ankle": (0.0, 0.0, -0.42), "spine3": (0.0, 0.0, 0.05), "foot": (0.0, 0.12, -0.05), "neck": (0.0, 0.0, 0.22),
    "collar": (0.07, 0.0, 0.12), "head": (0.0, 0.0, 0.12), "shoulder": (0.1, 0.0, 0.0), "elbow": (0.27, 0.0, 0.0),
    "wrist": (0.25, 0.0, 0.0),
}  # fmt: skip


def rest_pose(skeleton: Skeleton = SMPLH52) -> np.ndarray:
    """(J, 3) a T pose [m], pelvis at (0, 0, 0.95), facing +y."""
    x = np.zeros((skeleton.num_joints, 3))
    x[0] = (0.0, 0.0, 0.95)
    for j in range(1, skeleton.num_joints):
        name = skeleton.joint_names[j]
        side = -1.0 if name.startswith("right") else 1.0
        key = next((k for k in _OFFSETS if k in name), None)
        if key is not None:
            off = np.array(_OFFSETS[key])
        else:  # finger segments: 3 cm outward, spread along y by finger
            finger = next(i for i, f in enumerate(("thumb", "index", "middle", "ring", "pinky")) if f in name)
            off = np.array([0.03, 0.02 * (1 - finger) if name[-1] == "1" else 0.0, 0.0])
        off = off * np.array([side, 1.0, 1.0])
        x[j] = x[skeleton.parents[j]] + off
    return x


def moving_person(N: int, *, y: float = 0.0, face_back: bool = False, phase: float = 0.0,
                  skeleton: Skeleton = SMPLH52) -> np.ndarray:
    """(N, J, 3) float32: a T pose swaying and waving its arms, at distance `y` along +y."""
    rest = rest_pose(skeleton)
    if face_back:
        rest = rest * np.array([-1.0, -1.0, 1.0])
    t = np.arange(N)[:, None, None] / 20.0
    out = rest[None] + np.array([0.0, y, 0.0])
    out = out + 0.03 * np.sin(2 * np.pi * 0.7 * t + phase) * np.array([1.0, 0.5, 0.0])
    arm = np.array(["elbow" in n or "wrist" in n or skeleton.hand[j] for j, n in enumerate(skeleton.joint_names)])
    out[:, arm, 2] += 0.05 * np.sin(2 * np.pi * 1.3 * t[:, :, 0] + phase)
    return out.astype(np.float32)
