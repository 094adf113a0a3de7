"""The placement predictor: where the reactor stands, frame by frame, read from the whole of the actor's motion.

The body stage sees the actor one window (1 s) at a time; a window in which the actor stands or starts to walk
cannot tell the start of an approach from the end of an interaction, so the sampled reactor stands at the
meeting place from the first frame (``bench/bench_placement.py``). This network sees seconds of the actor at
once (a centred receptive field of 125 frames, 6 s at 20 fps) and predicts, for every frame, the reactor's root
relative to the actor's: its offset in the actor's heading frame (+X forward, +Y to the actor's left) as a
Gaussian, a mean and a spread per axis. The placement guidance (:mod:`remos_sim.guidance.placement`) pulls a
sampled reactor that strays outside the spread back in; within it the sample is free.

Trained on the synthetic data (:mod:`remos_sim.train.placement`) with the Gaussian negative log-likelihood;
the input is the actor alone (:func:`placement_features`: the motion, not where it happens), so a rigid move of
the pair moves the prediction with it.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from remos_sim.motion.normalize import smoothed_heading
from remos_sim.nn.tcn import TemporalConvNet, load_folder, resample, save_folder
from remos_sim.nn.touch import touch_features
from remos_sim.skeleton import Skeleton

HEADING_HALF_WINDOW_S = 0.5  # [s] the actor's heading is its hip line averaged over +-this
READ_JOINTS = ("head", "left_wrist", "right_wrist")  # the joints whose place the predictor reads


def placement_features(actor_w: np.ndarray, skeleton: Skeleton, joints: tuple[str, ...] = READ_JOINTS) -> np.ndarray:
    """(N, 4 + 3 len(joints)) float32 features of the actor's motion: per frame, the root height [m], the root's
    horizontal velocity in the frame's heading frame [m/frame], the turn rate [rad/frame] and `joints`
    relative to the root in that frame [m] (:func:`remos_sim.nn.touch.touch_features`' columns).

    Only these: where the actor goes, turns and reaches, not its build. The collars', hips' and feet's places
    differ by skeleton convention (the CMU actor's hip joints stand 30 % wider than the generator's, its
    collars at the midline: 3 to 4 training standard deviations out), and a network that reads them misplaces
    a real actor's partner.
    """
    from remos_sim.skeleton import body_skeleton

    body = body_skeleton(skeleton)
    f = touch_features(actor_w, skeleton)
    cols = [2] + [3 * body.num_joints + k for k in range(3)]
    cols += [3 * body.joint_names.index(j) + a for j in joints for a in range(3)]
    return f[:, cols]


def actor_heading(actor_w: np.ndarray, skeleton: Skeleton, fps: float) -> np.ndarray:
    """(N,) [rad] the actor's heading at each frame: :func:`smoothed_heading` over +-HEADING_HALF_WINDOW_S."""
    return smoothed_heading(actor_w, skeleton, int(round(HEADING_HALF_WINDOW_S * fps)))


def heading_offsets(actor_w: np.ndarray, x_w: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """(N, 2) [m] the horizontal offset of (N, J, 3) `x_w`'s root from the actor's root, in the actor's heading
    frame of each frame (+X forward, +Y left), `heading` (N,) [rad]."""
    d = np.asarray(x_w, np.float64)[:, 0, :2] - np.asarray(actor_w, np.float64)[:, 0, :2]
    c, s = np.cos(heading), np.sin(heading)
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


@dataclasses.dataclass(frozen=True)
class PlacementConfig:
    """Attributes:
      num_features: F of :func:`placement_features`.
      fps: the frame rate the network was trained at [1/s]; other rates are resampled to it.
      d: channels; layers: residual blocks (dilations 1, 2, 4, ...); kernel: temporal kernel size.
      min_spread: [m] the smallest spread the network may predict (its log-spread is bounded below).
      joints: the joints :func:`placement_features` reads.
    """

    num_features: int
    fps: float = 20.0
    d: int = 96
    layers: int = 5
    kernel: int = 5
    min_spread: float = 0.05
    joints: tuple[str, ...] = READ_JOINTS

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "joints": list(self.joints)}

    @classmethod
    def from_dict(cls, d: dict) -> PlacementConfig:
        return cls(**{**d, "joints": tuple(d["joints"])})


class PlacementNet(TemporalConvNet):
    """(B, N, F) features -> the (B, N, 2) mean offset [m] and (B, N, 2) spread [m] (>= ``min_spread``)."""

    def __init__(self, cfg: PlacementConfig) -> None:
        super().__init__(cfg.num_features, 4, d=cfg.d, layers=cfg.layers, kernel=cfg.kernel)
        self.cfg = cfg

    def forward(self, feats: Tensor) -> tuple[Tensor, Tensor]:  # type: ignore[override]
        out = super().forward(feats)
        return out[..., :2], self.cfg.min_spread + torch.nn.functional.softplus(out[..., 2:])


def gaussian_nll(mean: Tensor, spread: Tensor, target: Tensor) -> Tensor:
    """The mean negative log-likelihood (up to a constant) of `target` under independent Gaussians per axis."""
    return (0.5 * ((target - mean) / spread) ** 2 + spread.log()).mean()


class PlacementPredictor:
    """A trained :class:`PlacementNet`; :meth:`predict` reads an actor clip."""

    def __init__(self, net: PlacementNet) -> None:
        self.net = net.eval()
        self.cfg = net.cfg

    def predict(self, actor_w: np.ndarray, skeleton: Skeleton, fps: float) -> tuple[np.ndarray, np.ndarray]:
        """The (N, 2) mean offset [m] of the reactor's root from the (N, J, 3) actor's in the actor's heading
        frame (:func:`heading_offsets`) and its (N, 2) spread [m], at every frame of the clip."""
        actor_w = np.asarray(actor_w, dtype=np.float64)
        actor_m = resample(actor_w, fps, self.cfg.fps)  # at the training rate
        with torch.no_grad():
            mean, spread = self.net(torch.from_numpy(placement_features(actor_m, skeleton, self.cfg.joints))[None])
        n = len(actor_w)
        return (resample(mean[0].numpy(), self.cfg.fps, fps, n).astype(np.float32),
                resample(spread[0].numpy(), self.cfg.fps, fps, n).astype(np.float32))


def save_placement(directory: str | os.PathLike, net: PlacementNet, *, meta: dict,
                   overwrite: bool = False) -> Path:
    """Writes ``placement.safetensors`` and ``config.json`` into `directory` atomically."""
    return save_folder(directory, "placement", net, net.cfg.to_dict(), meta=meta, overwrite=overwrite)


def load_placement(directory: str | os.PathLike) -> PlacementPredictor:
    """Reads a folder written by :func:`save_placement`.

    Raises:
      CheckpointError: where the folder, its config or its weights are missing or corrupt.
    """
    return PlacementPredictor(load_folder(directory, "placement",
                                          lambda d: PlacementNet(PlacementConfig.from_dict(d)), "placement predictor"))


def default_placement_dir() -> Path:
    """The shipped ``models/placement-synth`` (package data of an installed wheel, or the repository's)."""
    from remos_sim.resources import shipped_path

    return shipped_path("models", "placement-synth")
