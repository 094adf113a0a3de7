"""Posing one person on ``smplh52`` from a motion plan: trunk, legs, arms, hands.

A family fills a :class:`Person`'s plan arrays (pelvis path, heading, lean, hand targets, finger
curl), then calls :meth:`Person.build_trunk`, sets hand targets that may depend on the partner's
trunk, and calls :meth:`Person.build_arms` and :meth:`Person.build_hands`. Every joint is placed
as parent + rotation @ fixed offset or by two-bone IK, so bone lengths never change in a clip.
"""

from __future__ import annotations

import numpy as np

from remos_sim.skeleton import SMPLH52
from remos_sim.synth.body import Body
from remos_sim.synth.fingers import FINGER_IDX, finger_joints
from remos_sim.synth.gait import Feet, GaitStyle, plan_feet
from remos_sim.synth.geometry import apply, normalize, rot_x, rot_y, rot_z
from remos_sim.synth.ik import two_bone_ik

IDX = {n: i for i, n in enumerate(SMPLH52.joint_names)}
SIDES = ("left", "right")
SIGN = np.array([1.0, -1.0])  # +y (the person's left) for the left side


PELVIS_DOWN_ACC = 4.0  # the largest downward acceleration [m/s^2] of the pelvis's height profile
PELVIS_UP_ACC = 8.0  # the largest upward acceleration [m/s^2] it is smoothed to (where the reach allows)


def bounded_drop(z: np.ndarray, fps: float, acc: float) -> np.ndarray:
    """(N,) the highest height profile [m] at or below `z` (N,) [m] whose downward acceleration
    never exceeds `acc` [m/s^2]: the morphological opening of `z` by a parabola of curvature `acc`.

    The erosion (min over j of z_j + acc/2 (t_i - t_j)^2) and then the dilation (max over j of
    f_j - acc/2 (t_i - t_j)^2) stay below `z` (so a pelvis lowered to reach planted feet stays low
    enough), and a maximum of downward parabolas has a second difference >= -acc dt^2 everywhere:
    where `z` dips suddenly (a long step, a leg at full reach) the pelvis starts down in time.
    """
    t = np.arange(len(z)) / fps
    q = 0.5 * acc * (t[:, None] - t[None, :]) ** 2
    f = (z[None, :] + q).min(1)
    return (f[None, :] - q).max(1)


class Person:
    """One person's plan and pose over N frames.

    Plan arrays (set by the family before the build steps; world frame, metres, radians):
      root_xy (N, 2) pelvis path; heading (N,) yaw; crouch (N,) pelvis lowering [m];
      lean (N,) forward trunk pitch; side_lean (N,) trunk roll (+ toward the right);
      twist (N,) trunk yaw over the pelvis; head_yaw, head_pitch (N,).
    After :meth:`build_trunk`: ``joints`` (N, 52, 3) holds pelvis, spine, head, legs, collars and
    shoulders, ``R_torso`` (N, 3, 3) the chest frame, ``feet`` the footsteps, and the arm plan
    arrays hold defaults (hands hanging with the gait's arm swing): ``wrist_w`` (N, 2, 3),
    ``elbow_pole_w`` (N, 2, 3), ``palm_w`` (N, 2, 3) palm normals, ``hand_dir_w`` (N, 2, 3) with
    ``hand_dir_weight`` (N, 2) (0: the hand continues the forearm), ``curl`` (N, 2, 5), ``spread`` (N, 2).
    """

    def __init__(self, body: Body, n_frames: int, fps: float, gait: GaitStyle, *, arm_swing: float = 0.12):
        N = n_frames
        self.body, self.N, self.fps, self.gait, self.arm_swing = body, N, fps, gait, arm_swing
        self.t = np.arange(N) / fps
        self.root_xy = np.zeros((N, 2))
        self.heading = np.zeros(N)
        self.crouch = np.zeros(N)
        self.lean = np.zeros(N)
        self.side_lean = np.zeros(N)
        self.twist = np.zeros(N)
        self.head_yaw = np.zeros(N)
        self.head_pitch = np.zeros(N)
        self.joints = np.zeros((N, SMPLH52.num_joints, 3))
        self.feet: Feet | None = None

    # Trunk and legs --------------------------------------------------------------------------

    def build_trunk(self) -> None:
        b, J, N = self.body, self.joints, self.N
        self.feet = feet = plan_feet(self.root_xy, self.heading, b, self.fps, self.gait)
        R_pelvis = rot_z(self.heading) @ rot_x(0.3 * self.side_lean)
        hips = np.stack([apply(R_pelvis, np.broadcast_to(b.offset(f"{s}_hip"), (N, 3))) for s in SIDES], 1)
        # Pelvis height: standing height lowered by crouch and a small bob while a foot swings,
        # then low enough that both ankles are reachable (so planted feet never slide).
        swinging = (~feet.stance).any(1).astype(np.float64)
        bob = 0.012 * np.convolve(np.pad(swinging, 2, mode="edge"), np.full(5, 0.2), mode="valid")
        z = b.pelvis_z - self.crouch - bob
        reach = 0.995 * b.leg
        hip_xy = self.root_xy[:, None, :] + hips[..., :2]
        dxy = np.linalg.norm(hip_xy - feet.ankle_w[..., :2], axis=-1)
        z_max = feet.ankle_w[..., 2] + np.sqrt(np.maximum(reach**2 - dxy**2, 0.0)) - hips[..., 2]
        z_cap = np.minimum(z, z_max.min(1))
        z = bounded_drop(z_cap, self.fps, PELVIS_DOWN_ACC)
        # Where the profile turns back up it may do so sharply: round those corners too (a rise
        # bounded the same way, capped again by the reach) and bound the drop once more.
        z = bounded_drop(np.minimum(-bounded_drop(-z, self.fps, PELVIS_UP_ACC), z_cap), self.fps, PELVIS_DOWN_ACC)
        pelvis = np.concatenate([self.root_xy, z[:, None]], 1)
        J[:, IDX["pelvis"]] = pelvis
        for k, s in enumerate(SIDES):
            hip = pelvis + hips[:, k]
            yaw = 0.5 * (self.heading + self.feet.yaw[:, k])
            pole = np.stack([np.cos(yaw), np.sin(yaw), np.zeros(N)], -1)
            knee, ankle = two_bone_ik(hip, feet.ankle_w[:, k], pole, b.thigh, b.shin)
            J[:, IDX[f"{s}_hip"]], J[:, IDX[f"{s}_knee"]], J[:, IDX[f"{s}_ankle"]] = hip, knee, ankle
            # The ball of the foot keeps its planned offset from the (possibly clamped) ankle.
            J[:, IDX[f"{s}_foot"]] = ankle + (feet.toe_w[:, k] - feet.ankle_w[:, k])
        yaw = self.heading + self.twist
        rot = [
            rot_z(self.heading + f * self.twist) @ rot_y(f * self.lean) @ rot_x(f * self.side_lean)
            for f in (1 / 3, 2 / 3, 1.0)
        ]
        self.R_torso = rot[2]
        x = pelvis
        for name, R in zip(("spine1", "spine2", "spine3"), rot, strict=True):
            x = x + apply(R, np.broadcast_to(b.offset(name), (N, 3)))
            J[:, IDX[name]] = x
        J[:, IDX["neck"]] = x + apply(self.R_torso, np.broadcast_to(b.offset("neck"), (N, 3)))
        R_head = rot_z(yaw + self.head_yaw) @ rot_y(self.lean + self.head_pitch) @ rot_x(self.side_lean)
        J[:, IDX["head"]] = J[:, IDX["neck"]] + apply(R_head, np.broadcast_to(b.offset("head"), (N, 3)))
        for s in SIDES:
            c = x + apply(self.R_torso, np.broadcast_to(b.offset(f"{s}_collar"), (N, 3)))
            J[:, IDX[f"{s}_collar"]] = c
            J[:, IDX[f"{s}_shoulder"]] = c + apply(self.R_torso, np.broadcast_to(b.offset(f"{s}_shoulder"), (N, 3)))
        self._default_arms()

    def local(self, v: np.ndarray) -> np.ndarray:
        """Torso-frame vectors (N, ..., 3) or (3,) rotated into the world."""
        v = np.asarray(v, dtype=np.float64)
        if v.ndim == 1:
            v = np.broadcast_to(v, (self.N, 3))
        return np.einsum("nij,n...j->n...i", self.R_torso, v)

    def shoulder(self, k: int) -> np.ndarray:
        return self.joints[:, IDX[f"{SIDES[k]}_shoulder"]]

    def chest(self, height: float = 0.5) -> np.ndarray:
        """(N, 3) a point on the front of the chest [m]: `height` 0 at spine3, 1 at the neck."""
        s3, nk = self.joints[:, IDX["spine3"]], self.joints[:, IDX["neck"]]
        return s3 + height * (nk - s3) + self.local([0.11 * self.body.height / 1.7, 0.0, 0.0])

    def forward(self) -> np.ndarray:
        """(N, 3) the chest's forward direction."""
        return self.R_torso[:, :, 0]

    def _default_arms(self) -> None:
        N, b = self.N, self.body
        # Arm swing opposite to the legs: each hand moves with the other foot's forward offset.
        fwd = np.stack([np.cos(self.heading), np.sin(self.heading)], -1)
        foot_fwd = np.einsum("nkc,nc->nk", self.feet.ankle_w[..., :2] - self.root_xy[:, None], fwd)
        swing = np.clip(self.arm_swing * foot_fwd[:, ::-1] / 0.3, -0.25, 0.25)
        self.wrist_w = np.zeros((N, 2, 3))
        self.elbow_pole_w = np.zeros((N, 2, 3))
        self.palm_w = np.zeros((N, 2, 3))
        for k in range(2):
            hang = np.stack([0.03 + swing[:, k], np.full(N, SIGN[k] * 0.05), np.full(N, -0.96 * b.arm)], -1)
            self.wrist_w[:, k] = self.shoulder(k) + self.local(hang)
            self.elbow_pole_w[:, k] = self.local([-0.8, SIGN[k] * 0.45, -0.2])
            self.palm_w[:, k] = self.local([0.0, -SIGN[k], 0.0])
        self.hand_dir_w = np.zeros((N, 2, 3))
        self.hand_dir_weight = np.zeros((N, 2))
        self.curl = np.full((N, 2, 5), 0.3)
        self.spread = np.full((N, 2), 0.15)

    def reach(
        self, k: int, target_w: np.ndarray, weight: np.ndarray, *, palm_w=None, hand_dir_w=None, pole_w=None
    ) -> None:
        """Blends hand `k`'s wrist target (and palm normal, hand direction, elbow pole) toward world
        targets (N, 3) by `weight` (N,) in [0, 1]."""
        w = np.asarray(weight, dtype=np.float64)[:, None]
        self.wrist_w[:, k] = (1 - w) * self.wrist_w[:, k] + w * target_w
        if palm_w is not None:
            self.palm_w[:, k] = normalize((1 - w) * self.palm_w[:, k] + w * normalize(palm_w))
        if hand_dir_w is not None:
            old = self.hand_dir_weight[:, k, None] * self.hand_dir_w[:, k]
            self.hand_dir_w[:, k] = normalize((1 - w) * old + w * normalize(hand_dir_w))
            self.hand_dir_weight[:, k] = np.maximum(self.hand_dir_weight[:, k], w[:, 0])
        if pole_w is not None:
            self.elbow_pole_w[:, k] = normalize((1 - w) * self.elbow_pole_w[:, k] + w * normalize(pole_w))

    def aim_hand(self, k: int, hand_dir_w: np.ndarray, weight: np.ndarray) -> None:
        """Blends only hand `k`'s direction (wrist to knuckles) toward `hand_dir_w` (N, 3) by `weight` (N,)."""
        w = np.asarray(weight, dtype=np.float64)[:, None]
        old = self.hand_dir_weight[:, k, None] * self.hand_dir_w[:, k]
        self.hand_dir_w[:, k] = normalize((1 - w) * old + w * normalize(hand_dir_w))
        self.hand_dir_weight[:, k] = np.maximum(self.hand_dir_weight[:, k], w[:, 0])

    # Arms and hands --------------------------------------------------------------------------

    def build_arms(self) -> None:
        b, J = self.body, self.joints
        for k, s in enumerate(SIDES):
            elbow, wrist = two_bone_ik(
                self.shoulder(k), self.wrist_w[:, k], self.elbow_pole_w[:, k], b.upper_arm, b.forearm
            )
            J[:, IDX[f"{s}_elbow"]], J[:, IDX[f"{s}_wrist"]] = elbow, wrist
        self.hand_frame = self._hand_frames()

    def _hand_frames(self) -> np.ndarray:
        """(N, 2, 3, 3) hand frames (columns e1 along the hand, e2 toward the thumb, e3 palm normal)."""
        J = self.joints
        out = np.zeros((self.N, 2, 3, 3))
        for k, s in enumerate(SIDES):
            forearm = normalize(J[:, IDX[f"{s}_wrist"]] - J[:, IDX[f"{s}_elbow"]])
            w = self.hand_dir_weight[:, k, None]
            e1 = normalize((1 - w) * forearm + w * self.hand_dir_w[:, k])
            n = self.palm_w[:, k]
            e3 = n - np.sum(n * e1, -1, keepdims=True) * e1
            # A palm normal along the hand has no meaning: fall back on the torso's sideways axis.
            fallback = self.local([0.0, -SIGN[k], 0.0])
            fallback = fallback - np.sum(fallback * e1, -1, keepdims=True) * e1
            e3 = normalize(np.where(np.linalg.norm(e3, axis=-1, keepdims=True) > 1e-3, e3, fallback))
            # Thumb side: for the right hand e2 = e1 x e3, for the left hand e3 x e1.
            e2 = np.cross(e1, e3) if k == 1 else np.cross(e3, e1)
            out[:, k] = np.stack([e1, e2, e3], -1)
        return out

    def finger_positions(self, curl: np.ndarray | None = None) -> np.ndarray:
        """(N, 2, 5, 3, 3) finger joints for `curl` (N, 2, 5) (default: the plan's)."""
        curl = self.curl if curl is None else curl
        wrists = self.joints[:, [IDX["left_wrist"], IDX["right_wrist"]]]
        return finger_joints(wrists, self.hand_frame, self.body, curl, self.spread)

    def build_hands(self) -> None:
        fj = self.finger_positions()
        for k in range(2):
            self.joints[:, FINGER_IDX[k].reshape(-1)] = fj[:, k].reshape(self.N, 15, 3)
