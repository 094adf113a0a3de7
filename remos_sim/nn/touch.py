"""The touch predictor: where an interaction calls for touch, read from the actor's motion alone.

A small temporal convolution network maps the actor's body motion to per-frame probabilities of touch
pairs: a part of the reactor against a part of the actor (``reactor:right_hand`` against
``actor:right_hand`` in a handshake, ``reactor:chest`` against ``actor:left_hand`` in a push). It is
trained on the planned contacts of the synthetic data (:mod:`remos_sim.train.touch`) and tells the
contact-seeking guidance (:mod:`remos_sim.guidance.contact`) which parts to bring together, when.

The input is the actor alone, so the prediction does not depend on the sample being guided: a
reactor whose hand the network leaves 25 cm short is still asked to touch.

Parts are the contact parts of :data:`remos_sim.capsules.CONTACT_PARTS`. A pair is written
``"reactor:<part>|actor:<part>"``; at least one of the two parts is a hand (the touching side).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from remos_sim.capsules import CONTACT_PARTS
from remos_sim.errors import InputError
from remos_sim.motion.normalize import hip_joints, hip_line_yaw, rotate_z
from remos_sim.nn.tcn import TemporalConvNet, load_folder, resample, save_folder
from remos_sim.skeleton import Skeleton, body_skeleton

HANDS = ("left_hand", "right_hand")


def touch_pairs() -> tuple[str, ...]:
    """Every pair the predictor scores: hand against hand, an actor hand against a reactor part, a
    reactor hand against an actor part (each unordered pair once)."""
    others = [p for p in CONTACT_PARTS if p not in HANDS]
    pairs = [f"reactor:{r}|actor:{a}" for r in HANDS for a in HANDS]
    pairs += [f"reactor:{p}|actor:{h}" for h in HANDS for p in others]
    pairs += [f"reactor:{h}|actor:{p}" for h in HANDS for p in others]
    return tuple(pairs)


def pair_of_contact(contact: dict) -> str:
    """The pair name of a planned contact of ``meta_json["contacts"]`` (``{"hand", "other", ...}``)."""
    a, b = contact["hand"], contact["other"]
    if a.startswith("actor:"):
        a, b = b, a
    return f"{a}|{b}"


def mirror_pair(pair: str) -> str:
    """The pair with left and right exchanged on both sides (for mirrored clips)."""
    return pair.replace("left", "\0").replace("right", "left").replace("\0", "right")


def touch_targets(contacts: Sequence[dict], num_frames: int, pairs: Sequence[str]) -> np.ndarray:
    """(N, P) float32 0/1: the planned contacts as per-frame pair labels (frames ``[start, end)``)."""
    out = np.zeros((num_frames, len(pairs)), np.float32)
    index = {p: i for i, p in enumerate(pairs)}
    for c in contacts:
        k = index.get(pair_of_contact(c))
        if k is None:
            raise InputError(f"touch: planned contact {c} is not one of the predictor's pairs")
        out[max(0, int(c["start"])) : min(num_frames, int(c["end"])), k] = 1.0
    return out


def touch_features(actor_w: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """(N, F) float32 features of the actor's body motion, each frame in its own heading frame.

    Per frame: the body joints relative to the root, turned so that the hips face +X (3 J_B values),
    the root height, the root's horizontal velocity in that frame [m/frame] and the turn rate
    [rad/frame]: the motion, not where the actor is in the world.
    """
    body = body_skeleton(skeleton)
    x = np.asarray(actor_w, dtype=np.float64)[:, : body.num_joints]
    left, right = hip_joints(body)
    side = x[:, left] - x[:, right]
    yaw = hip_line_yaw(side)  # (N,) facing of each frame (0 = +X)
    root = x[:, 0]
    # each frame its own batch entry of rotate_z (one turn per frame); the root over the origin
    local = rotate_z((x - root[:, None] * np.array([1.0, 1.0, 0.0]))[:, None], -yaw)[:, 0]
    vel = np.diff(root, axis=0, prepend=root[:1])
    vel = rotate_z(vel[:, None, None], -yaw)[:, 0, 0, :2]
    turn = np.angle(np.exp(1j * np.diff(yaw, prepend=yaw[:1])))
    feats = np.concatenate([local.reshape(len(x), -1), vel, turn[:, None]], axis=1)
    return feats.astype(np.float32)


@dataclasses.dataclass(frozen=True)
class TouchConfig:
    """Attributes:
      pairs: the P pairs scored (:func:`touch_pairs`).
      num_features: F of :func:`touch_features`.
      fps: the frame rate the network was trained at [1/s]; other rates are resampled to it.
      d: channels; layers: residual blocks (dilations 1, 2, 4, ...); kernel: temporal kernel size.
      threshold: probability above which a pair is called for.
    """

    pairs: tuple[str, ...]
    num_features: int
    fps: float = 20.0
    d: int = 96
    layers: int = 4
    kernel: int = 5
    threshold: float = 0.5

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "pairs": list(self.pairs)}

    @classmethod
    def from_dict(cls, d: dict) -> TouchConfig:
        return cls(**{**d, "pairs": tuple(d["pairs"])})


class TouchNet(TemporalConvNet):
    """(B, N, F) features -> (B, N, P) logits; receptive field ``1 + (kernel-1) (2^layers - 1)`` frames (61 at
    the defaults: 3 s at 20 fps)."""

    def __init__(self, cfg: TouchConfig) -> None:
        super().__init__(cfg.num_features, len(cfg.pairs), d=cfg.d, layers=cfg.layers, kernel=cfg.kernel)
        self.cfg = cfg


class TouchPredictor:
    """A trained :class:`TouchNet` with its configuration; :meth:`predict` scores an actor clip."""

    def __init__(self, net: TouchNet) -> None:
        self.net = net.eval()
        self.cfg = net.cfg

    def predict(self, actor_w: np.ndarray, skeleton: Skeleton, fps: float) -> np.ndarray:
        """(N, P) float32 probability that each pair touches at each frame of the (N, J, 3) actor [m]."""
        actor_w = np.asarray(actor_w, dtype=np.float64)
        actor_m = resample(actor_w, fps, self.cfg.fps)  # at the training rate
        with torch.no_grad():
            x = torch.from_numpy(touch_features(actor_m, skeleton))[None]
            p = torch.sigmoid(self.net(x))[0].numpy()
        return resample(p, self.cfg.fps, fps, len(actor_w)).astype(np.float32)


def save_touch(directory: str | os.PathLike, net: TouchNet, *, meta: dict, overwrite: bool = False) -> Path:
    """Writes ``touch.safetensors`` and ``config.json`` into `directory` atomically."""
    return save_folder(directory, "touch", net, net.cfg.to_dict(), meta=meta, overwrite=overwrite)


def load_touch(directory: str | os.PathLike) -> TouchPredictor:
    """Reads a folder written by :func:`save_touch`.

    Raises:
      CheckpointError: where the folder, its config or its weights are missing or corrupt.
    """
    return TouchPredictor(load_folder(directory, "touch", lambda d: TouchNet(TouchConfig.from_dict(d)),
                                      "touch predictor"))


def default_touch_dir() -> Path:
    """The shipped ``models/touch-synth`` (package data of an installed wheel, or the repository's)."""
    from remos_sim.resources import shipped_path

    return shipped_path("models", "touch-synth")
