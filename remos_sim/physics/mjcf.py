"""MJCF humanoids built with ``mujoco.MjSpec``: one person's body from a skeleton and bone lengths.

Each skeleton joint is a body whose origin is the joint; its rest offset from the parent comes from
the clip (bone lengths, and the rigid layout of joints with several children such as the pelvis)
with bone directions of a canonical T-pose (Z up, facing -Y, left +X). A body with children gets a
3-DoF joint as three hinges (the middle hinge along the bone, so the representation singularity sits
at 90 degrees of twist), finger bodies get hinge chains, the root gets three slides and three hinges
(yaw, then the two tilts). ``qpos`` is therefore a plain vector of positions [m] and angles [rad]
(no quaternions), and ``nq == nv``.

Geometry is THE capsule table of :func:`remos_sim.capsules.body_capsules`; each capsule sits on the
body of its bone's first joint. The feet add a box sole under the ankle for stable ground contact
(:func:`remos_sim.physics.ground.sole_model`); the foot capsule and the shin capsule do not touch the
ground (:func:`remos_sim.physics.ground.ground_capsules`), so the soles alone carry a standing person.
Masses follow de Leva's segment fractions of a total mass from the standing height (``bmi * height**2``).

Collision groups (contype/conaffinity bits): persons collide with each other and with the ground,
never with themselves; soles collide with the ground only; foot and shin capsules with the other person only.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from remos_sim.capsules import CapsuleSet, body_capsules
from remos_sim.errors import InputError
from remos_sim.motion.clip import PERSONS
from remos_sim.physics.ground import DEFAULT_FOOT, ground_capsules, sole_model
from remos_sim.skeleton import ANKLE_HEIGHT, SMPLH52, Skeleton

# Canonical SMPL-H T-pose offsets from the parent [m], Y up facing +Z (SMPL's frame); converted below.
_SMPLH_OFFSETS_YUP = {
    "left_hip": (0.058, -0.082, -0.018), "right_hip": (-0.060, -0.090, -0.013),
    "spine1": (0.004, 0.124, -0.038), "left_knee": (0.043, -0.386, 0.008),
    "right_knee": (-0.043, -0.383, -0.005), "spine2": (0.004, 0.138, 0.027),
    "left_ankle": (-0.015, -0.427, -0.037), "right_ankle": (0.019, -0.420, -0.035),
    "spine3": (0.0, 0.056, 0.002), "left_foot": (0.041, -0.060, 0.122),
    "right_foot": (-0.035, -0.062, 0.130), "neck": (-0.013, 0.212, -0.033),
    "left_collar": (0.072, 0.120, -0.019), "right_collar": (-0.083, 0.119, -0.011),
    "head": (0.010, 0.089, 0.050), "left_shoulder": (0.123, 0.045, -0.019),
    "right_shoulder": (-0.113, 0.047, -0.008), "left_elbow": (0.255, -0.016, -0.023),
    "right_elbow": (-0.260, -0.014, -0.031), "left_wrist": (0.266, 0.009, -0.004),
    "right_wrist": (-0.269, -0.007, -0.006),
    # left-hand fingers; the right hand mirrors x
    "index1": (0.095, -0.003, 0.025), "index2": (0.034, -0.003, 0.0), "index3": (0.023, -0.002, 0.0),
    "middle1": (0.095, -0.001, 0.001), "middle2": (0.035, -0.002, -0.002), "middle3": (0.025, -0.002, -0.001),
    "pinky1": (0.078, -0.009, -0.040), "pinky2": (0.022, -0.002, -0.006), "pinky3": (0.018, -0.002, -0.003),
    "ring1": (0.089, -0.004, -0.021), "ring2": (0.031, -0.002, -0.004), "ring3": (0.023, -0.002, -0.002),
    "thumb1": (0.025, -0.014, 0.035), "thumb2": (0.025, -0.010, 0.025), "thumb3": (0.022, -0.005, 0.020),
}  # fmt: skip
_YUP_TO_ZUP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

# de Leva (1996) mass fractions by capsule part group (arm = upper arm + forearm, leg = thigh + shank).
_MASS_FRACTION = {"torso": 0.497, "head": 0.081, "arm": 0.088, "hand": 0.012, "leg": 0.293, "foot": 0.029}

# Joint ranges [deg] as (first, middle = twist, last) hinge ranges of the body's joint.
_RANGES_DEG = {
    "hip": ((-140, 45), (-50, 50), (-70, 70)),
    "knee": ((-10, 165), (-40, 40), (-25, 25)),
    "ankle": ((-70, 70), (-45, 45), (-60, 60)),
    "spine": ((-70, 70), (-60, 60), (-60, 60)),
    "neck": ((-90, 90), (-90, 90), (-90, 90)),
    "collar": ((-60, 60), (-60, 60), (-60, 60)),
    "shoulder": ((-178, 178), (-150, 150), (-178, 178)),
    "elbow": ((-170, 170), (-150, 150), (-170, 170)),
    "wrist": ((-100, 100), (-100, 100), (-100, 100)),
    "root": ((-180, 180), (-180, 180), (-180, 180)),
}
_FINGER_FLEX_DEG = (-30.0, 120.0)
_FINGER_SPREAD_DEG = (-40.0, 40.0)
_THUMB_DEG = (-100.0, 100.0)

# PD gains kp [N m / rad] by joint group for a 70 kg person (scaled by mass / 70).
_KP = {
    "hip": 800.0, "knee": 600.0, "ankle": 400.0, "spine": 800.0, "neck": 150.0, "collar": 250.0,
    "shoulder": 250.0, "elbow": 150.0, "wrist": 40.0, "finger": 2.0, "thumb": 3.0,
}  # fmt: skip

# Joint torque bounds [N m] by joint group for a 70 kg person (scaled by mass / 70): generous human peak
# torques (hip and knee extension ~250-300 N m, ankle ~200, shoulder ~100, elbow ~70, wrist ~20), used to
# bound the tracker's feed-forward torques so that an infeasible target cannot demand kilonewton-metres.
_TAU_MAX = {
    "hip": 400.0, "knee": 350.0, "ankle": 250.0, "spine": 400.0, "neck": 80.0, "collar": 150.0,
    "shoulder": 150.0, "elbow": 100.0, "wrist": 30.0, "finger": 3.0, "thumb": 4.0,
}  # fmt: skip

# Collision bits: actor capsules, actor foot/shin capsules, reactor capsules, reactor foot/shin capsules, soles, ground.
_A, _AF, _R, _RF, _SOLE, _GROUND = 1, 2, 4, 8, 16, 32
_COLLIDE = {
    _A: _R | _RF | _GROUND, _AF: _R | _RF, _R: _A | _AF | _GROUND, _RF: _A | _AF,
    _SOLE: _GROUND, _GROUND: _A | _R | _SOLE,
}  # fmt: skip


@dataclasses.dataclass(frozen=True, kw_only=True)
class HumanoidConfig:
    """How a person's humanoid is built.

    Attributes:
      bmi: body-mass index [kg/m^2]; total mass = bmi * standing height^2, unless `mass` is given.
      mass: total mass [kg], or None for the BMI rule.
      kp_scale: factor on all joint PD stiffnesses.
      damping_ratio: joint PD damping kv = damping_ratio * kp [s].
      armature: rotor inertia added to every body hinge [kg m^2] (finger hinges get a tenth).
      root_armature: inertia added to the three root hinges [kg m^2]: it keeps the mass matrix regular
        where the root's Euler chain nears its singularity (a tilt of 90 degrees, a humanoid lying down).
      sole_width: width of the box sole [m]; sole_thickness: its height [m].
      ankle_height: default ankle height above the sole [m] where no clip gives one.
      friction: sliding friction of soles and capsules.
      hand_friction: (sliding, torsional, rolling) friction of the palm and finger capsules (a grip that
        holds through a shake needs more than the body's sliding friction, and torsional friction so the
        clasped hands do not spin about their contact normal).
      hand_condim: contact dimensionality of the palm and finger capsules (3: sliding friction only,
        4: and torsional, 6: and rolling); MuJoCo uses the larger condim of a geom pair.
      hand_solref: (time constant [s], damping ratio) of the palm and finger capsules' contacts.
      hand_solimp: the five ``solimp`` values of the palm and finger capsules' contacts.
      finger_kp_scale: factor on the PD stiffness of the finger and thumb hinges (and on their torque
        bounds, :func:`joint_torque_limits`), so that fingers closed past a contact press on it.
    """

    bmi: float = 22.5
    mass: float | None = None
    kp_scale: float = 1.0
    damping_ratio: float = 0.08
    armature: float = 0.02
    root_armature: float = 0.1
    sole_width: float = 0.09
    sole_thickness: float = 0.03
    ankle_height: float = ANKLE_HEIGHT
    friction: float = 1.0
    hand_friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)
    hand_condim: int = 3
    hand_solref: tuple[float, float] = (0.02, 1.0)
    hand_solimp: tuple[float, float, float, float, float] = (0.9, 0.95, 0.001, 0.5, 2.0)
    finger_kp_scale: float = 1.0

    def __post_init__(self) -> None:
        if len(self.hand_friction) != 3 or min(self.hand_friction) < 0:
            raise InputError(f"hand_friction must be 3 non-negative values, got {self.hand_friction}")
        if self.hand_condim not in (1, 3, 4, 6):
            raise InputError(f"hand_condim must be 1, 3, 4 or 6, got {self.hand_condim}")
        if len(self.hand_solref) != 2 or len(self.hand_solimp) != 5:
            raise InputError("hand_solref takes 2 values, hand_solimp 5")
        if self.finger_kp_scale <= 0:
            raise InputError(f"finger_kp_scale must be positive, got {self.finger_kp_scale}")
        if not 10.0 <= self.bmi <= 50.0:
            raise InputError(f"bmi must be in [10, 50] kg/m^2, got {self.bmi}")
        if self.mass is not None and not 20.0 <= self.mass <= 250.0:
            raise InputError(f"mass must be in [20, 250] kg, got {self.mass}")
        if self.kp_scale <= 0 or self.damping_ratio < 0 or self.armature < 0 or self.root_armature < 0:
            raise InputError("kp_scale must be positive, damping_ratio and armature non-negative")


@dataclasses.dataclass(frozen=True, eq=False)
class BodyGeometry:
    """One person's rest geometry.

    Attributes:
      skeleton: the person's skeleton.
      offsets: (J, 3) rest offset of each joint from its parent [m] (the root's is zero); the rest
        pose is a T-pose, Z up, facing -Y, left +X, with every body frame aligned with the world.
      ankle_height: (2,) height of the left and right ankle above the sole [m].
    """

    skeleton: Skeleton
    offsets: np.ndarray
    ankle_height: np.ndarray

    @property
    def rest_positions(self) -> np.ndarray:
        """(J, 3) joint positions of the rest pose with the root at the origin [m]."""
        x = np.zeros_like(self.offsets)
        for j, p in enumerate(self.skeleton.parents):
            if p >= 0:
                x[j] = x[p] + self.offsets[j]
        return x


def _template(skeleton: Skeleton) -> np.ndarray | None:
    """(J, 3) canonical rest offsets (Z up) for SMPL-H joints, or None for other skeletons."""
    out = np.zeros((skeleton.num_joints, 3))
    for j, name in enumerate(skeleton.joint_names[1:], start=1):
        key = name
        if name not in _SMPLH_OFFSETS_YUP:
            side, _, finger = name.partition("_")
            if finger not in _SMPLH_OFFSETS_YUP or side not in ("left", "right"):
                return None
            key = finger
        v = np.asarray(_SMPLH_OFFSETS_YUP[key], dtype=np.float64)
        if key != name and name.startswith("right_"):
            v = v * np.array([-1.0, 1.0, 1.0])
        out[j] = _YUP_TO_ZUP @ v
    if skeleton.joint_names[0] != "pelvis":
        return None
    return out


def _kabsch(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(3, 3) rotation R minimizing sum |R src_i - dst_i|^2 for points (K, 3)."""
    H = src.T @ dst
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    return Vt.T @ np.diag([1.0, 1.0, d]) @ U.T


def person_geometry(skeleton: Skeleton, positions: np.ndarray | None = None, *,
                    config: HumanoidConfig | None = None) -> BodyGeometry:
    """The rest geometry of one person from their joint positions, or canonical where None.

    Args:
      skeleton: the person's skeleton.
      positions: (N, J, 3) world joint positions [m] of the person over a clip, or None.
      config: supplies the default ankle height.

    Bone lengths are the clip's medians. A joint with several children keeps the clip's rigid layout
    of those children (averaged after Kabsch alignment to the template per frame); a single child
    takes the template's direction. The toe bone's pitch is set so the sole is flat when the clip's
    foot is flat (the ankle and toe heights of the clip's stance frames).
    """
    config = config or HumanoidConfig()
    J = skeleton.num_joints
    template = _template(skeleton)
    if positions is None:
        if template is None:
            raise InputError(f"skeleton {skeleton.name!r} has no canonical rest pose; a clip is needed")
        ankle_h = np.full(2, config.ankle_height)
        return BodyGeometry(skeleton, template, ankle_h)
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim != 3 or x.shape[1:] != (J, 3):
        raise InputError(f"positions must have shape (N, {J}, 3), got {x.shape}")
    if template is None and skeleton.rest_offsets is not None:  # the source's rest pose (BVH OFFSETs)
        template = np.asarray(skeleton.rest_offsets, dtype=np.float64)
    elif template is None:  # a generic skeleton of unknown rest pose: the first frame
        template = np.zeros((J, 3))
        template[1:] = x[0, 1:] - x[0, list(skeleton.parents[1:])]
    lengths = np.zeros(J)
    lengths[1:] = np.median(skeleton.bone_lengths(x), axis=0)
    offsets = np.zeros((J, 3))
    for j in range(J):
        kids = [c for c, p in enumerate(skeleton.parents) if p == j]
        for c in kids:
            t = template[c]
            offsets[c] = t / max(np.linalg.norm(t), 1e-9) * lengths[c]
        long_kids = [c for c in kids if lengths[c] > 0.01]
        if len(long_kids) >= 2:
            src = offsets[long_kids]
            d = x[:, long_kids] - x[:, j : j + 1]
            if np.linalg.matrix_rank(src, tol=1e-3) >= 2:
                rest = np.mean([_kabsch(f, src) @ f.T for f in d], axis=0).T  # (K, 3) in template frame
                offsets[long_kids] = rest
    # Flat-foot pitch of the toe bone, and the ankle height above the sole, from the stance frames.
    ankle_h = np.full(2, config.ankle_height)
    for side in range(2):
        a, t = skeleton.ankles[side], skeleton.toes[side]
        if t == a or skeleton.parents[t] != a:
            continue
        za, zt = np.percentile(x[:, a, 2], 5), np.percentile(x[:, t, 2], 5)
        ankle_h[side] = float(np.clip(za, 0.03, 0.15))
        L = lengths[t]
        h = offsets[t].copy()
        h[2] = 0.0
        h /= max(np.linalg.norm(h), 1e-9)
        v = float(np.clip(zt - za, -0.9 * L, 0.3 * L))
        offsets[t] = h * np.sqrt(max(L * L - v * v, 0.0)) + np.array([0.0, 0.0, v])
    return BodyGeometry(skeleton, offsets, ankle_h)


# Joint classification ----------------------------------------------------------------------------


def _group(name: str) -> str:
    n = name.lower()
    for key, group in (("thumb", "thumb"), ("index", "finger"), ("middle", "finger"), ("ring", "finger"),
                       ("pinky", "finger"), ("collar", "collar"), ("shoulder", "shoulder"),
                       ("elbow", "elbow"), ("wrist", "wrist"), ("hip", "hip"), ("knee", "knee"),
                       ("ankle", "ankle"), ("neck", "neck"), ("head", "neck"), ("spine", "spine"),
                       ("pelvis", "spine")):
        if key in n:
            return group
    # generic names
    for key, group in (("forearm", "elbow"), ("hand", "wrist"), ("arm", "shoulder"), ("upleg", "hip"),
                       ("thigh", "hip"), ("leg", "knee"), ("foot", "ankle"), ("toe", "ankle"),
                       ("back", "spine"), ("chest", "spine")):
        if key in n:
            return group
    return "spine"


@dataclasses.dataclass(frozen=True)
class PersonLayout:
    """Where a person's joints, bodies and capsules are in the compiled scene.

    Attributes:
      prefix: ``actor/`` or ``reactor/``.
      qpos_adr: (2,) first and one-past-last qpos index (== dof index, nq == nv).
      body_ids: (J,) body id of each skeleton joint.
      root_dofs: (6,) dof indices of the root slides (x, y, z) and hinges (yaw, then tilts).
      joint_dofs: (D,) dof indices of the body hinges (actuated).
      actuator_ids: (D,) actuator of each body hinge, same order.
      root_actuator_ids: (6,) residual actuators of the root, or empty.
      geom_ids: (G,) collision geoms of the person; geom_part: their part names (capsule names).
      mass: total mass [kg].
    """

    prefix: str
    qpos_adr: tuple[int, int]
    body_ids: np.ndarray
    root_dofs: np.ndarray
    joint_dofs: np.ndarray
    actuator_ids: np.ndarray
    root_actuator_ids: np.ndarray
    geom_ids: np.ndarray
    geom_part: tuple[str, ...]
    mass: float

    @property
    def nq(self) -> int:
        return self.qpos_adr[1] - self.qpos_adr[0]


def toeless_ankles(skeleton: Skeleton) -> tuple[int, ...]:
    """The ankle joints of `skeleton` without a toe joint below them (a foot the motion does not pose)."""
    return tuple(a for a, t in zip(skeleton.ankles, skeleton.toes, strict=True) if a == t)


def _hinge_axes(skeleton: Skeleton, j: int, offsets: np.ndarray) -> list[tuple[np.ndarray, tuple[float, float], str]]:
    """The hinges of joint j's body: (axis in the body frame, range [rad], group) in chain order."""
    name = skeleton.joint_names[j]
    group = _group(name)
    kids = [c for c, p in enumerate(skeleton.parents) if p == j]
    toeless = not kids and j in toeless_ankles(skeleton)  # the foot turns about the ankle to stand flat
    if not kids and not toeless:
        return []
    if toeless:
        group = "ankle"
    if skeleton.hand[j] and group in ("finger", "thumb"):
        bone = offsets[kids[0]]
        d = bone / max(np.linalg.norm(bone), 1e-9)
        flex = np.cross(d, [0.0, 0.0, -1.0])
        flex = flex / max(np.linalg.norm(flex), 1e-9) if np.linalg.norm(flex) > 1e-6 else np.array([0.0, 1.0, 0.0])
        first = name[-1] == "1"
        if group == "thumb":
            axes = [np.eye(3)[k] for k in range(3)] if first else [flex, np.array([0.0, 0.0, 1.0])]
            return [(a, tuple(np.radians(_THUMB_DEG)), group) for a in axes]
        out = [(np.array([0.0, 0.0, 1.0]), tuple(np.radians(_FINGER_SPREAD_DEG)), group)] if first else []
        out.append((flex, tuple(np.radians(_FINGER_FLEX_DEG)), group))
        return out
    # body joint: three hinges, the middle one along the (longest) child bone (a toe-less foot's rest direction)
    bone = np.asarray(DEFAULT_FOOT) if toeless else offsets[max(kids, key=lambda c: np.linalg.norm(offsets[c]))]
    twist = int(np.argmax(np.abs(bone))) if np.linalg.norm(bone) > 1e-6 else 2
    others = [k for k in range(3) if k != twist]
    order = [others[0], twist, others[1]]
    ranges = _RANGES_DEG.get(group, _RANGES_DEG["spine"])
    return [(np.eye(3)[k], tuple(np.radians(r)), group) for k, r in zip(order, ranges, strict=True)]


def _capsule_masses(caps: CapsuleSet, seg0: np.ndarray, seg1: np.ndarray, total: float) -> np.ndarray:
    """(C,) capsule masses [kg]: de Leva part fractions, split within a part by capsule volume."""
    L = np.linalg.norm(seg1 - seg0, axis=-1)
    vol = np.pi * caps.radius**2 * L + 4.0 / 3.0 * np.pi * caps.radius**3
    groups = np.array(["hand" if p == "finger" else p for p in caps.part])
    present = {g: _MASS_FRACTION.get(g, 0.05) for g in set(groups)}
    norm = sum(present.values())
    m = np.zeros(len(caps))
    for g, frac in present.items():
        sel = groups == g
        m[sel] = total * frac / norm * vol[sel] / vol[sel].sum()
    return m


def standing_height(geom: BodyGeometry) -> float:
    """Rest standing height [m]: from the sole to the top of the highest capsule."""
    x = geom.rest_positions
    caps = body_capsules(geom.skeleton)
    _, hi = caps.segments(x)
    lo_, _ = caps.segments(x)
    top = max(np.max(hi[:, 2] + caps.radius), np.max(lo_[:, 2] + caps.radius))
    bottom = min(x[a, 2] - h for a, h in zip(geom.skeleton.ankles, geom.ankle_height, strict=True))
    return float(top - bottom)


def total_mass(geom: BodyGeometry, config: HumanoidConfig) -> float:
    """The person's total mass [kg] (config.mass, else the BMI rule on the standing height)."""
    if config.mass is not None:
        return float(config.mass)
    return float(np.clip(config.bmi * standing_height(geom) ** 2, 35.0, 140.0))


def add_person(spec, geom: BodyGeometry, *, person: int, config: HumanoidConfig,
               residual_force: float = 0.0, residual_torque: float = 0.0,
               root_pos: Sequence[float] = (0.0, 0.0, 1.0)) -> None:
    """Adds one humanoid to `spec` (an ``mujoco.MjSpec``), named ``actor/...`` or ``reactor/...``.

    Args:
      person: 0 for the actor, 1 for the reactor (names and collision bits).
      residual_force, residual_torque: bounds [N], [N m] of the residual root actuators (residual force
        control); 0 leaves them out.
      root_pos: where the root body sits at qpos = 0 (the root slides move it from there).
    """
    import mujoco

    sk = geom.skeleton
    prefix = f"{PERSONS[person]}/"
    caps = body_capsules(sk)
    x = geom.rest_positions
    seg0, seg1 = caps.segments(x)
    mass = total_mass(geom, config)
    # a toe-less foot has no capsule of its own: its sole carries its mass (de Leva's foot, one side)
    sole_mass = {a: mass * _MASS_FRACTION["foot"] / 2 for a in toeless_ankles(sk)}
    cap_mass = _capsule_masses(caps, seg0, seg1, mass - sum(sole_mass.values()))
    bit, foot_bit = (_A, _AF) if person == 0 else (_R, _RF)
    mscale = mass / 70.0
    bodies = {}
    for j, p in enumerate(sk.parents):
        parent = spec.worldbody if p < 0 else bodies[p]
        pos = root_pos if p < 0 else geom.offsets[j]
        b = parent.add_body(name=prefix + sk.joint_names[j], pos=[float(v) for v in pos])
        bodies[j] = b
        if p < 0:
            for k, ax in enumerate(("x", "y", "z")):
                b.add_joint(name=f"{prefix}root_{ax}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=np.eye(3)[k])
            for k, ax in ((2, "yaw"), (0, "tilt_x"), (1, "tilt_y")):
                b.add_joint(name=f"{prefix}root_{ax}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=np.eye(3)[k],
                            armature=config.root_armature)
            continue
    # hinges after all bodies exist (axes need the children's offsets)
    actuated = []
    for j in range(sk.num_joints):
        hinges = _hinge_axes(sk, j, geom.offsets) if j > 0 else []
        if j == 0:
            kids = [c for c, p in enumerate(sk.parents) if p == 0]
            hinges = []  # the root's rotation is the root hinges
            del kids
        for k, (axis, rng, group) in enumerate(hinges):
            name = f"{prefix}{sk.joint_names[j]}_{k}"
            arm = config.armature * (0.1 if group in ("finger", "thumb") else 1.0)
            bodies[j].add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[float(v) for v in axis],
                                range=[float(rng[0]), float(rng[1])], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                                armature=arm, damping=0.0)
            actuated.append((name, group))
    on_ground = ground_capsules(sk)
    for c in range(len(caps)):
        a = int(caps.a[c])
        p0, p1 = seg0[c] - x[a], seg1[c] - x[a]
        cbit = bit if on_ground[c] else foot_bit  # feet and shins meet the ground through the soles only
        kw = dict(name=prefix + caps.names[c], mass=float(cap_mass[c]), friction=[config.friction, 0.005, 0.0001],
                  contype=cbit, conaffinity=_COLLIDE[cbit])
        if caps.part[c] in ("hand", "finger"):  # the grip: its own friction, condim and contact softness
            kw.update(friction=[float(v) for v in config.hand_friction], condim=int(config.hand_condim),
                      solref=[float(v) for v in config.hand_solref], solimp=[float(v) for v in config.hand_solimp])
        if np.linalg.norm(p1 - p0) < 1e-4:
            bodies[a].add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=[float(v) for v in p0],
                               size=[float(caps.radius[c]), 0, 0], **kw)
        else:
            bodies[a].add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[float(v) for v in (*p0, *p1)],
                               size=[float(caps.radius[c]), 0, 0], **kw)
    soles = sole_model(geom, config)
    for side in range(2):
        a = sk.ankles[side]
        foot_name = next((caps.names[c] for c in range(len(caps)) if caps.part[c] == "foot" and caps.a[c] == a),
                         sk.joint_names[a])
        bodies[a].add_geom(name=f"{prefix}{foot_name}_sole", type=mujoco.mjtGeom.mjGEOM_BOX,
                           pos=[float(v) for v in soles.center[side]], quat=[float(v) for v in soles.quat[side]],
                           size=[float(v) for v in soles.half[side]],
                           mass=float(sole_mass.get(a, 0.0)), contype=_SOLE, conaffinity=_COLLIDE[_SOLE],
                           friction=[config.friction, 0.005, 0.0001])
    for name, group in actuated:
        kp = _KP.get(group, 300.0) * mscale * config.kp_scale
        if group in ("finger", "thumb"):
            kp *= config.finger_kp_scale
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=kp, kv=kp * config.damping_ratio)
    if residual_force > 0 or residual_torque > 0:
        for ax in ("x", "y", "z", "yaw", "tilt_x", "tilt_y"):
            lim = residual_force if len(ax) == 1 else residual_torque
            name = f"{prefix}root_{ax}"
            act = spec.add_actuator(name=f"{name}_residual", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_motor()
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-lim, lim]


@dataclasses.dataclass(frozen=True, kw_only=True)
class SceneConfig:
    """The simulated scene.

    Attributes:
      timestep: physics step [s].
      ground_friction: sliding friction of the ground plane.
      residual_force, residual_torque: bounds [N], [N m] of each person's residual root actuators; 0 omits them.
      humanoid: how each humanoid is built.
    """

    timestep: float = 1.0 / 480.0
    ground_friction: float = 1.0
    residual_force: float = 0.0
    residual_torque: float = 0.0
    humanoid: HumanoidConfig = dataclasses.field(default_factory=HumanoidConfig)

    def __post_init__(self) -> None:
        if not 0 < self.timestep <= 0.1:
            raise InputError(f"timestep must be in (0, 0.1] s, got {self.timestep}")
        if self.residual_force < 0 or self.residual_torque < 0:
            raise InputError("residual bounds must be non-negative")


def build_scene(persons: Sequence[BodyGeometry], config: SceneConfig | None = None, *,
                residual_limits: Sequence[tuple[float, float]] | None = None):
    """An ``mujoco.MjSpec`` with a ground plane and one or two humanoids (actor first).

    The scene's qpos is the actor's joints, then the reactor's. `residual_limits` gives each person's
    residual (force [N], torque [N m]) bounds and overrides the config's.
    """
    import mujoco

    config = config or SceneConfig()
    if not 1 <= len(persons) <= 2:
        raise InputError(f"a scene holds one or two persons, got {len(persons)}")
    spec = mujoco.MjSpec()
    spec.modelname = "remos_pair" if len(persons) == 2 else "remos_humanoid"
    spec.compiler.degree = False
    spec.option.timestep = config.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.worldbody.add_geom(name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                            contype=_GROUND, conaffinity=_COLLIDE[_GROUND],
                            friction=[config.ground_friction, 0.005, 0.0001])
    spec.worldbody.add_light(name="sun", pos=[0, 0, 6], dir=[0, 0, -1])
    for i, g in enumerate(persons):
        rf, rt = (config.residual_force, config.residual_torque) if residual_limits is None else residual_limits[i]
        add_person(spec, g, person=i, config=config.humanoid, residual_force=rf, residual_torque=rt,
                   root_pos=(0.0, 0.0, 0.0))
    return spec


def compile_scene(spec):
    """(MJCF XML, MjModel compiled from that XML): the saved XML reproduces the simulated model exactly."""
    import mujoco

    xml = spec.to_xml()
    return xml, mujoco.MjModel.from_xml_string(xml)


def person_layout(model, person: int, skeleton: Skeleton) -> PersonLayout:
    """Indices of one person's joints, bodies, actuators and geoms in a compiled scene."""
    import mujoco

    prefix = f"{PERSONS[person]}/"
    body_ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, prefix + n) for n in skeleton.joint_names])
    if (body_ids < 0).any():
        raise InputError(f"the scene has no {PERSONS[person]} humanoid for skeleton {skeleton.name!r}")
    jnt_ids = [j for j in range(model.njnt) if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or "")
               .startswith(prefix)]
    adr = (int(model.jnt_qposadr[jnt_ids[0]]), int(model.jnt_qposadr[jnt_ids[-1]]) + 1)
    root_dofs = np.array([model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{prefix}root_{a}")]
                          for a in ("x", "y", "z", "yaw", "tilt_x", "tilt_y")])
    acts, dofs, racts = [], [], []
    for a in range(model.nu):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or ""
        if not name.startswith(prefix):
            continue
        if name.endswith("_residual"):
            racts.append(a)
        else:
            acts.append(a)
            dofs.append(int(model.jnt_dofadr[model.actuator_trnid[a, 0]]))
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in set(body_ids.tolist())]
    parts = []
    for g in geoms:
        n = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)[len(prefix):]
        parts.append(n[: -len("_sole")] if n.endswith("_sole") else n)
    mass = float(model.body_subtreemass[body_ids[0]])
    return PersonLayout(prefix, adr, body_ids, root_dofs, np.array(dofs, dtype=np.int64),
                        np.array(acts, dtype=np.int64), np.array(racts, dtype=np.int64),
                        np.array(geoms, dtype=np.int64), tuple(parts), mass)


def joint_torque_limits(model, layout: PersonLayout, skeleton: Skeleton, *, finger_scale: float = 1.0) -> np.ndarray:
    """(D,) bound [N m] of each actuated body hinge of a person (``layout.joint_dofs`` order): the group's
    ``_TAU_MAX`` scaled by the person's mass / 70 kg, the finger and thumb hinges' also by `finger_scale`
    (``HumanoidConfig.finger_kp_scale``)."""
    import mujoco

    names = {f"{layout.prefix}{n}": n for n in skeleton.joint_names}
    out = np.zeros(len(layout.joint_dofs))
    for k, dof in enumerate(layout.joint_dofs):
        jname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(model.dof_jntid[dof]))
        body = names.get(jname.rsplit("_", 1)[0], jname[len(layout.prefix):])
        group = _group(body)
        out[k] = _TAU_MAX.get(group, 300.0) * (finger_scale if group in ("finger", "thumb") else 1.0)
    return out * layout.mass / 70.0


DEFAULT_FILES = ("humanoid_smplh52.xml", "humanoid_smplh22.xml", "pair_smplh52.xml")


def write_default_mjcf(out_dir, *, overwrite: bool = False, config: SceneConfig | None = None) -> list:
    """Writes the canonical humanoid (``humanoid_smplh52.xml``, ``humanoid_smplh22.xml``) and the default
    pair scene (``pair_smplh52.xml``) to `out_dir`; returns the paths."""
    from pathlib import Path

    from remos_sim.fileio import write_text_atomic
    from remos_sim.skeleton import SMPLH22

    out_dir = Path(out_dir)
    paths = []
    for name, persons in (("humanoid_smplh52", [SMPLH52]), ("humanoid_smplh22", [SMPLH22]),
                          ("pair_smplh52", [SMPLH52, SMPLH52])):
        geoms = [person_geometry(s) for s in persons]
        xml, _ = compile_scene(build_scene(geoms, config))
        paths.append(write_text_atomic(out_dir / f"{name}.xml", xml, overwrite=overwrite))
    return paths
