"""The shared import loop (remos_sim.datasets.common) and the helpers the format tests use.

`rigid_motion` makes joint positions by forward kinematics of a skeleton with fixed bone lengths
(legs down, spine up, arms sideways; Z up, metres), so a correct loader reads back bones of constant
length and the head above the feet.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from remos_sim.datasets.common import bone_deviation, place_on_floor, up_check
from remos_sim.skeleton import SMPLH22, Skeleton

_LEG = ("leg", "hip", "knee", "ankle", "foot", "heel", "toe")
_ARM = ("shoulder", "arm", "elbow", "wrist", "hand", "collar", "pinky", "ring", "middle", "index", "thumb")


def _side(name: str) -> float:
    n = name.lower()
    if "left" in n or (n[0] == "l" and n[1:] in ("shoulder", "elbow", "wrist", "hip", "knee", "heel", "toes", "head")):
        return 1.0
    if "right" in n or (n[0] == "r" and n[1:] in ("shoulder", "elbow", "wrist", "hip", "knee", "heel", "toes", "head")):
        return -1.0
    return 0.0


def rest_offsets(skeleton: Skeleton) -> np.ndarray:
    """(J, 3) offsets from the parent [m], Z up: a standing person facing +x."""
    off = np.zeros((skeleton.num_joints, 3))
    for j, (n, p) in enumerate(zip(skeleton.joint_names, skeleton.parents, strict=True)):
        if p < 0:
            continue
        low, s = n.lower(), _side(n)
        pn = skeleton.joint_names[p].lower()
        finger = skeleton.hand[j]
        if any(k in low for k in _LEG):
            first = not any(k in pn for k in _LEG)
            off[j] = (0.0, 0.1 * s, -0.05) if first else ((0.12, 0, -0.02) if "toe" in low else (0.0, 0.0, -0.4))
        elif any(k in low for k in _ARM) or finger:
            length = 0.03 if finger else (0.15 if "shoulder" in low or "collar" in low else 0.28)
            off[j] = (0.01 * (j % 3), (s or _side(pn) or 1.0) * length, 0.0)
        else:
            off[j] = (0.0, 0.0, 0.12 if "end" not in low else 0.08)
    return off


def rigid_motion(skeleton: Skeleton, n: int, seed: int, *, x0: float = 0.0) -> tuple[np.ndarray, dict]:
    """(n, J, 3) float64 world positions [m] of a moving rigid skeleton, and its local motion.

    Returns also {"rot": (n, J) Rotation list per joint, "root": (n, 3), "offsets": (J, 3)} so a test can
    write the same motion as BVH channels.
    """
    rng = np.random.default_rng(seed)
    J = skeleton.num_joints
    off = rest_offsets(skeleton)
    t = np.linspace(0, 2 * np.pi, n)[:, None]
    phase, amp = rng.uniform(0, 2 * np.pi, (1, J, 3)), rng.uniform(5, 20, (1, J, 3))
    ang = amp * np.sin(t[..., None] + phase)  # (n, J, 3) degrees
    ang[:, 0] *= 0.5
    rot = Rotation.from_euler("ZXY", ang.reshape(-1, 3), degrees=True)
    R = rot.as_matrix().reshape(n, J, 3, 3)
    root = np.stack([x0 + 0.3 * np.sin(t[:, 0]), 0.2 * np.cos(t[:, 0]), 0.95 + 0.02 * np.sin(3 * t[:, 0])], axis=1)
    Rw = np.empty_like(R)
    p = np.empty((n, J, 3))
    for j, par in enumerate(skeleton.parents):
        if par < 0:
            Rw[:, j], p[:, j] = R[:, j], root
        else:
            Rw[:, j] = Rw[:, par] @ R[:, j]
            p[:, j] = p[:, par] + Rw[:, par] @ off[j]
    return p, {"angles_zxy": ang, "root": root, "offsets": off}


def read_json(path) -> dict:
    return json.loads(path.read_text())


# The checks themselves -------------------------------------------------------------------------


def test_bone_deviation_is_zero_for_rigid_motion_and_finds_a_stretched_bone():
    x, _ = rigid_motion(SMPLH22, 40, seed=1)
    dev, _ = bone_deviation(SMPLH22, x)
    assert dev < 1e-9
    y = x.copy()
    ankle, toe = SMPLH22.index("left_ankle"), SMPLH22.index("left_foot")  # left_foot is a leaf
    y[30:, toe] = y[30:, ankle] + 0.9 * (y[30:, toe] - y[30:, ankle])  # 10% shorter in the last 10 frames
    dev, b = bone_deviation(SMPLH22, y)
    assert tuple(SMPLH22.bones[b]) == (ankle, toe)
    assert dev == pytest.approx(0.1, rel=1e-9)

def test_up_check_tells_z_up_from_y_up():
    x, _ = rigid_motion(SMPLH22, 30, seed=2)
    assert up_check(SMPLH22, x)["axis"] == "+z"
    assert up_check(SMPLH22, x)["head_above_feet"] == 1.0
    y_up = np.stack([x[..., 0], x[..., 2], -x[..., 1]], axis=-1)  # the same motion with Y up
    assert up_check(SMPLH22, y_up)["axis"] == "+y"


def test_floor_shared_keeps_relative_heights_each_puts_both_on_the_floor():
    a, _ = rigid_motion(SMPLH22, 20, seed=3)
    r = a + (1.0, 0.0, 0.3)  # the reactor 30 cm higher (a lift)
    feet = list(SMPLH22.ankles + SMPLH22.toes)
    a2, r2, _ = place_on_floor(a, r, SMPLH22, "shared")
    assert a2[:, feet, 2].min() == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(r2 - a2, r - a, atol=1e-12)
    a3, r3, _ = place_on_floor(a, r, SMPLH22, "each")
    assert r3[:, feet, 2].min() == pytest.approx(0.0, abs=1e-12)
    a4, r4, shift = place_on_floor(a, r, SMPLH22, "none")
    assert a4 is a and shift == (0.0, 0.0)
