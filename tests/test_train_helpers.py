"""Tiny smplh52 pair data for the training and evaluation tests (no tests here; imported by them).

Two persons of a fixed rest pose (bone offsets of a rough human) face each other 1 m apart; each
joint moves along smooth sinusoids. Family ``slow`` and family ``fast`` differ in frequency, so a
classifier can tell them apart.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from remos_sim.motion.clip import PairClip, save_pair
from remos_sim.skeleton import SMPLH52


def rest_pose() -> np.ndarray:
    """(J, 3) a rest pose [m] built from random but fixed bone offsets, pelvis at 0.9 m."""
    rng = np.random.default_rng(123)
    sk = SMPLH52
    pos = np.zeros((sk.num_joints, 3))
    pos[0] = (0, 0, 0.9)
    for j in range(1, sk.num_joints):
        p = sk.parents[j]
        scale = 0.03 if sk.hand[j] else 0.15
        off = rng.normal(size=3) * scale
        if sk.joint_names[j] in ("left_knee", "right_knee", "left_ankle", "right_ankle"):
            off = np.array([0.0, 0.0, -0.42])
        if sk.joint_names[j] in ("left_foot", "right_foot"):
            off = np.array([0.0, 0.12, -0.06])
        pos[j] = pos[p] + off
    return pos


def make_clip(seed: int, frames: int = 40, family: str = "slow") -> PairClip:
    rng = np.random.default_rng(seed)
    sk = SMPLH52
    rest = rest_pose()
    t = np.arange(frames)[:, None, None] / 20.0
    freq = 0.5 if family == "slow" else 2.0
    def person(offset):
        phase = rng.uniform(0, 2 * np.pi, size=(1, sk.num_joints, 3))
        amp = np.where(np.asarray(sk.hand)[None, :, None], 0.01, 0.05)
        x = rest[None] + amp * np.sin(2 * np.pi * freq * t + phase)
        x = x + np.asarray(offset)[None, None, :] + 0.1 * np.sin(2 * np.pi * 0.3 * t) * np.array([1.0, 0, 0])
        return x
    actor = person((0.0, 0.0, 0.0))
    reactor = person((0.0, 1.0, 0.0))
    reactor = actor * 0.0 + reactor  # same shape
    # the reactor copies the actor's arm motion half a second later: something to learn
    arms = [sk.index(n) for n in ("left_elbow", "right_elbow", "left_wrist", "right_wrist")]
    lag = 10
    reactor[lag:, arms] = actor[:-lag, arms] + np.array([0.0, 1.0, 0.0])
    return PairClip(actor=actor.astype(np.float32), reactor=reactor.astype(np.float32), skeleton=sk, fps=20.0,
                    body_only=False, meta={"family": family})


def make_dataset(root: Path, *, train: int = 6, val: int = 2, test: int = 2, frames: int = 40) -> Path:
    """Writes root/{train,val,test}/*.npz; returns root."""
    k = 0
    for split, n in (("train", train), ("val", val), ("test", test)):
        for i in range(n):
            fam = "slow" if i % 2 == 0 else "fast"
            save_pair(make_clip(k, frames, fam), root / split / f"clip_{i:03d}.npz")
            k += 1
    return root
