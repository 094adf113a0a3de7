"""Body proportions of one synthetic person: bone lengths fixed per clip, rest offsets [m].

Offsets are in the person's local frame (x forward, y left, z up) for the SMPL-H joint layout of
``smplh52``, taken from SMPL-H's neutral rest skeleton (about 1.70 m tall) and scaled per person.
Every joint is later placed as ``parent + rotation @ offset`` or by two-bone IK at exact bone
length, so the bone lengths of a clip are those of its :class:`Body`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

# Reference skeleton (scale 1, about 1.70 m). Trunk offsets from the parent joint, local frame [m].
_REF_TRUNK = {
    "left_hip": (-0.016, 0.059, -0.086),
    "spine1": (-0.025, 0.0, 0.122),
    "spine2": (0.020, 0.0, 0.136),
    "spine3": (0.003, 0.0, 0.056),
    "neck": (-0.030, 0.0, 0.210),
    "head": (0.045, 0.0, 0.088),
    "left_collar": (-0.019, 0.075, 0.112),
    "left_shoulder": (-0.014, 0.116, 0.044),
}
_REF_THIGH, _REF_SHIN = 0.385, 0.420  # hip-knee, knee-ankle [m]
_REF_UPPER_ARM, _REF_FOREARM = 0.258, 0.262  # shoulder-elbow, elbow-wrist [m]
_REF_ANKLE_Z = 0.085  # ankle height over the ground when the foot is flat [m]
_REF_FOOT = 0.138  # ankle to the ball of the foot (``left_foot``) [m]
_TOE_Z = 0.040  # the foot joint's height when flat: the foot capsule's radius, so it rests on z = 0 [m]
_REF_HEAD_TOP = 0.130  # top of the skull above the SMPL head joint [m]

# Hands, in the hand frame: e1 along the hand (wrist to fingers), e2 toward the thumb side,
# e3 the palm normal (the way the palm faces). Rows in smplh52 finger order.
FINGER_ORDER = ("index", "middle", "pinky", "ring", "thumb")
_REF_FINGER_BASE = np.array(
    [
        (0.086, 0.023, -0.004),  # index1
        (0.091, 0.001, -0.004),  # middle1
        (0.076, -0.037, -0.004),  # pinky1
        (0.085, -0.019, -0.004),  # ring1
        (0.024, 0.024, 0.014),  # thumb1
    ]
)
_REF_PHALANX = np.array([(0.038, 0.024), (0.042, 0.027), (0.030, 0.019), (0.039, 0.025), (0.034, 0.030)])


@dataclasses.dataclass(frozen=True, kw_only=True)
class Body:
    """One person's proportions.

    Attributes:
      height: standing height [m] (head joint plus the skull above it).
      trunk: local rest offsets [m] of the trunk joints from their parents (left side; the right
        side mirrors y).
      thigh, shin, upper_arm, forearm: limb bone lengths [m].
      ankle_z: ankle height over the ground with the foot flat [m].
      foot: ankle to ball-of-foot length [m]; toe_z: the ball joint's height when flat [m].
      finger_base: (5, 3) wrist-to-knuckle offsets in the hand frame [m]; phalanx: (5, 2) lengths [m].
      pelvis_z: standing pelvis height [m] (knees slightly bent).
    """

    height: float
    trunk: dict
    thigh: float
    shin: float
    upper_arm: float
    forearm: float
    ankle_z: float
    foot: float
    toe_z: float
    finger_base: np.ndarray
    phalanx: np.ndarray
    pelvis_z: float

    def offset(self, name: str) -> np.ndarray:
        """(3,) local rest offset [m] of trunk joint `name` from its parent (either side)."""
        if name.startswith("right_"):
            x, y, z = self.trunk["left_" + name[len("right_") :]]
            return np.array([x, -y, z])
        return np.array(self.trunk[name])

    @property
    def leg(self) -> float:
        return self.thigh + self.shin

    @property
    def arm(self) -> float:
        return self.upper_arm + self.forearm

    @property
    def shoulder_width(self) -> float:
        """Shoulder joint to shoulder joint [m]."""
        return 2 * (self.trunk["left_collar"][1] + self.trunk["left_shoulder"][1])

    def params(self) -> dict:
        """JSON-safe summary for ``meta_json``."""
        return {
            "height_m": round(self.height, 4),
            "leg_m": round(self.leg, 4),
            "arm_m": round(self.arm, 4),
            "shoulder_width_m": round(self.shoulder_width, 4),
        }


# the trunk offsets whose heights make the upper body's
UPPER_BODY = ("spine1", "spine2", "spine3", "neck", "head", "left_collar", "left_shoulder")
_HEAD_CHAIN = ("spine1", "spine2", "spine3", "neck", "head")  # pelvis to head joint


def with_upper_body_scale(body: Body, f: float) -> Body:
    """`body` with the heights of its upper body scaled by `f` (the z of the spine, neck, head, collar and
    shoulder offsets; legs, arms, widths and the skull as they were) and its height to match.

    Captured skeletons differ most here: the CMU pair's BVH conversion stands its shoulders 0.30 m over the
    pelvis, SMPL-H's reference 0.46 m (bench/bench_realism.py).
    """
    trunk = {k: (x, y, f * z) if k in UPPER_BODY else (x, y, z) for k, (x, y, z) in body.trunk.items()}
    dz = sum(trunk[k][2] - body.trunk[k][2] for k in _HEAD_CHAIN)
    return dataclasses.replace(body, trunk=trunk, height=body.height + dz)


def sample_body(rng: np.random.Generator, *, height_range: tuple[float, float] = (1.50, 1.95)) -> Body:
    """A random person: height uniform in `height_range` [m], limb, width and hand ratios varied."""
    height = float(rng.uniform(*height_range))
    k_leg, k_arm = rng.uniform(0.94, 1.06), rng.uniform(0.93, 1.07)
    k_shoulder, k_hip, k_hand = rng.uniform(0.90, 1.12), rng.uniform(0.90, 1.10), rng.uniform(0.92, 1.08)
    return make_body(height, k_leg=k_leg, k_arm=k_arm, k_shoulder=k_shoulder, k_hip=k_hip, k_hand=k_hand)


def make_body(height: float, *, k_leg: float = 1.0, k_arm: float = 1.0, k_shoulder: float = 1.0, k_hip: float = 1.0,
              k_hand: float = 1.0) -> Body:
    """The reference person scaled to `height` [m], its legs, arms, shoulder and hip widths and hands by the
    further ratios `k_*` (1: the reference proportions)."""
    s = height / reference_height()
    ref = _REF_TRUNK
    # The trunk takes up whatever the legs do not, so the height comes out exact.
    leg_z = s * k_leg * (_leg_stand_z() + _REF_ANKLE_Z) + s * -ref["left_hip"][2]
    trunk_z_ref = sum(ref[k][2] for k in ("spine1", "spine2", "spine3", "neck", "head")) + _REF_HEAD_TOP
    k_trunk = (height - leg_z) / (s * trunk_z_ref)
    trunk = {}
    for k, (x, y, z) in ref.items():
        f = s * (k_trunk if k in ("spine1", "spine2", "spine3", "neck", "head") else 1.0)
        if k == "left_hip":
            trunk[k] = (s * x, s * k_hip * y, s * z)
        elif k in ("left_collar", "left_shoulder"):
            trunk[k] = (s * x, s * k_shoulder * y, s * z)
        else:
            trunk[k] = (f * x, f * y, f * z)
    ls = s * k_leg
    return Body(
        height=height,
        trunk=trunk,
        thigh=ls * _REF_THIGH,
        shin=ls * _REF_SHIN,
        upper_arm=s * k_arm * _REF_UPPER_ARM,
        forearm=s * k_arm * _REF_FOREARM,
        ankle_z=ls * _REF_ANKLE_Z,
        foot=s * _REF_FOOT,
        toe_z=_TOE_Z,
        finger_base=s * k_hand * _REF_FINGER_BASE,
        phalanx=s * k_hand * _REF_PHALANX,
        pelvis_z=ls * (_leg_stand_z() + _REF_ANKLE_Z) + s * -ref["left_hip"][2],
    )


def hand_for_arm(arm_m: float) -> Body:
    """The reference person whose arm (shoulder to elbow to wrist) is `arm_m` [m] long: its hand
    (``finger_base``, ``phalanx``) is the generator's for that arm (hands scale with the arm, the hand ratio 1).
    The whole arm, not the forearm alone: a BVH conversion may cut one segment short (the CMU pair's forearm
    is 0.19 m of its 0.48 m arm, SMPL-H's 0.26 of 0.52)."""
    return make_body(reference_height() * arm_m / (_REF_UPPER_ARM + _REF_FOREARM))


def _leg_stand_z() -> float:
    """Hip-to-ankle height of the reference leg standing with knees slightly bent [m]."""
    return 0.985 * (_REF_THIGH + _REF_SHIN)


def reference_height() -> float:
    """Standing height of the reference skeleton [m]."""
    ref = _REF_TRUNK
    trunk = sum(ref[k][2] for k in ("spine1", "spine2", "spine3", "neck", "head"))
    return _REF_ANKLE_Z + _leg_stand_z() - ref["left_hip"][2] + trunk + _REF_HEAD_TOP
