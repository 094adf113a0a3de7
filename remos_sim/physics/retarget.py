"""Retargeting: world joint positions to a humanoid's ``qpos`` by damped least squares.

Per frame, the joint positions of the model's bodies are pulled onto the targets by Gauss-Newton steps
``dq = (J^T J + lambda^2 I)^-1 J^T e`` with the analytical position Jacobian of every body
(``a_d x (x_b - p_d)`` for a hinge with world axis ``a_d`` through ``p_d``, ``a_d`` for a slide, the
same as ``mj_jacBody``), projected onto the joint ranges, warm-started from the previous frame.

Contact-aware retargeting (:func:`close_touches`, or ``retarget(..., touch=plan, partner=...)``): where a
touch plan calls for one of the person's hands to touch the partner and the kinematics leaves its palm
and finger capsules a few centimetres short, the frame is solved again from its plain solution with an
extra objective per palm and finger capsule within `touch_reach` of the partner, ``touch_weight * plan weight *
(d + touch_press)^2`` on its surface distance d to the nearest capsule of the called-for partner part (the
partner's pose as retargeted) where d > -touch_press: the hand closes onto the partner, a little past the
surface so that the tracked fingers press. A capsule that the closure would sink deeper than both that and
its plain depth is held there by the same term (a finger pushed deep inside the partner's hand ends up on
its far side in the simulation, hooked). Only the hinges of that arm (collar to fingertips) move, within
the same joint ranges. The closure is whole over a planned window and blends in over the `touch_ramp`
frames before it and out over those after it; the other frames keep the plain solution bit for bit. Either
person's hands can be called for (:func:`hand_calls`): the tracker closes the reactor's onto the actor, then
the actor's onto the reactor's body.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from remos_sim.capsules import CONTACT_PARTS, body_capsules, contact_part_indices
from remos_sim.errors import InputError
from remos_sim.motion.clip import PERSONS
from remos_sim.physics.blas import single_blas_thread
from remos_sim.physics.ground import DEFAULT_FOOT
from remos_sim.physics.mjcf import (
    BodyGeometry,
    HumanoidConfig,
    build_scene,
    compile_scene,
    person_layout,
    toeless_ankles,
)

LOST_FACTOR = 5.0  # a warm start more than LOST_FACTOR * restart_mm off may jump (RetargetConfig)


@dataclasses.dataclass(frozen=True, kw_only=True)
class RetargetConfig:
    """Damped least squares settings.

    Attributes:
      damping: lambda [m]: regularizes the step where the Jacobian is rank deficient.
      max_iters: Gauss-Newton steps per frame (the first frame gets four times as many).
      tol: stop once the largest step is below this [rad or m].
      hand_weight: weight of finger joints relative to body joints.
      foot_weight: weight of the ankles and toes relative to the other body joints. A pose the humanoid
        cannot take exactly (bone lengths that vary, as in a sampled motion) is then fitted with the feet
        where the input has them and the error moved to the upper body: feet fitted 8 cm too high leave
        the tracked humanoid standing in the air.
      restart_mm: a frame whose warm-started solution stays further than this from its target (mean
        joint distance [mm]) is solved again from :meth:`PersonKinematics.initial_qpos`; the better
        solution is kept if it is continuous with the previous frame (see `restart_max_jump`). Where a
        restart ends above zero (a pose out of the humanoid's reach, as a sample's whose bone lengths
        vary), the next restart waits until the error is `restart_mm` above that level (a restart
        at every frame of such a clip costs time and finds nothing).
      restart_max_jump: the largest hinge change [rad] from the previous frame that a restarted solution
        may make (unlimited hinges, the root's, compared modulo 2 pi) unless the warm start is lost (more
        than ``LOST_FACTOR * restart_mm`` off): a restart that switches the limbs to another inverse
        kinematics branch would make the tracker's targets jump within one frame.
      touch_weight: contact-aware retargeting (module doc): weight of a palm or finger capsule's
        surface-distance residual relative to one joint's position residual.
      touch_press: how far past the partner's surface [m] a called-for hand's capsules are pulled (a
        grasp closes a little past the contact, so the tracked fingers press on it).
      touch_reach: capsules further than this [m] from the partner part in the plain solution are left
        where they are (the hand is not near the partner: the plan's window and the motion disagree).
      touch_ramp: frames before and after a planned window over which the closure blends in and out (0: none).
    """

    damping: float = 0.02
    max_iters: int = 12
    tol: float = 1e-5
    hand_weight: float = 1.0
    foot_weight: float = 4.0
    restart_mm: float = 10.0
    restart_max_jump: float = 1.0
    touch_weight: float = 5.0
    touch_press: float = 0.002
    touch_reach: float = 0.08
    touch_ramp: int = 3

    def __post_init__(self) -> None:
        if self.touch_weight < 0 or not 0 <= self.touch_press <= 0.03 or self.touch_reach <= 0 or self.touch_ramp < 0:
            raise InputError("touch_weight and touch_ramp must be non-negative, touch_press in [0, 0.03] m, "
                             "touch_reach positive")
        if (self.damping <= 0 or self.max_iters < 1 or self.tol <= 0 or self.restart_mm <= 0
                or self.restart_max_jump <= 0):
            raise InputError("damping, tol, restart_mm and restart_max_jump must be positive, max_iters at least 1")
        if not (self.hand_weight > 0 and self.foot_weight > 0):
            raise InputError(f"hand_weight and foot_weight must be positive, got {self.hand_weight}, "
                             f"{self.foot_weight}")


@dataclasses.dataclass(frozen=True, eq=False)
class RetargetResult:
    """Attributes:
    qpos: (N, nq) float64 generalized positions of the person's humanoid.
    positions: (N, J, 3) model joint positions at `qpos` [m].
    residual_mm: (N,) mean joint distance between model and target per frame [mm].
    """

    qpos: np.ndarray
    positions: np.ndarray
    residual_mm: np.ndarray


class PersonKinematics:
    """A single humanoid (no ground needed) for retargeting: forward kinematics and body Jacobians."""

    def __init__(self, geom: BodyGeometry, humanoid: HumanoidConfig | None = None) -> None:
        import mujoco

        from remos_sim.physics.mjcf import SceneConfig

        self.geom = geom
        _, self.model = compile_scene(build_scene([geom], SceneConfig(humanoid=humanoid or HumanoidConfig())))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.layout = person_layout(m, 0, geom.skeleton)
        self.body_ids = self.layout.body_ids
        # dof -> joint, and which dofs move which bodies (ancestor-or-self)
        self.dof_jnt = np.asarray(m.dof_jntid)
        self.is_slide = np.asarray(m.jnt_type)[self.dof_jnt] == mujoco.mjtJoint.mjJNT_SLIDE
        anc = np.zeros((len(self.body_ids), m.nv), dtype=bool)
        dof_body = np.asarray(m.dof_bodyid)
        for i, b in enumerate(self.body_ids):
            a = int(b)
            while a > 0:
                anc[i] |= dof_body == a
                a = int(m.body_parentid[a])
        self.ancestor = anc
        self.unlimited = (m.jnt_limited[self.dof_jnt] == 0) & ~self.is_slide  # (nv,) the root's hinges
        self.lo = np.where(m.jnt_limited[self.dof_jnt] > 0, m.jnt_range[self.dof_jnt, 0], -np.inf)
        self.hi = np.where(m.jnt_limited[self.dof_jnt] > 0, m.jnt_range[self.dof_jnt, 1], np.inf)
        sk = geom.skeleton
        self._children = [[c for c, p in enumerate(sk.parents) if p == j] for j in range(sk.num_joints)]
        # per joint body: (qpos addresses, intrinsic Euler sequence) of its three basis-axis hinges, else None
        self._body_hinges = []
        for b in self.body_ids:
            jids = [int(m.body_jntadr[b]) + k for k in range(int(m.body_jntnum[b]))]
            jids = [i for i in jids if m.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
            axes = np.asarray(m.jnt_axis[jids]) if jids else np.zeros((0, 3))
            basis = [int(np.argmax(a)) for a in axes if np.isclose(a.max(), 1.0)]
            if len(jids) == 3 and len(basis) == 3 and len(set(basis)) == 3:
                self._body_hinges.append((np.asarray(m.jnt_qposadr[jids]), "".join("XYZ"[k] for k in basis)))
            else:
                self._body_hinges.append(None)
        # toe-less feet: (ankle body, shin body, qpos addresses, Euler sequence) of those with 3 hinges
        self._flat_feet = [(int(self.body_ids[a]), int(self.body_ids[sk.parents[a]]), *self._body_hinges[a])
                           for a in toeless_ankles(sk) if self._body_hinges[a] is not None]

    def arm_dofs(self, side: str) -> np.ndarray:
        """(D_a,) dof indices of the `side` arm's hinges, collar to fingertips (empty where the skeleton
        has no ``<side>_wrist`` with three ancestors)."""
        sk = self.geom.skeleton
        name = f"{side}_wrist"
        if name not in sk.joint_names:
            return np.zeros(0, np.int64)
        top = sk.joint_names.index(name)
        for _ in range(3):  # wrist -> elbow -> shoulder -> collar
            top = sk.parents[top]
            if top <= 0:
                return np.zeros(0, np.int64)
        below = np.zeros(sk.num_joints, bool)
        for j, p in enumerate(sk.parents):
            below[j] = j == top or (p >= 0 and below[p])  # parents come before their children
        bodies = self.body_ids[below]
        return np.flatnonzero(np.isin(np.asarray(self.model.dof_bodyid), bodies) & ~self.is_slide)

    def flatten_feet(self, qpos: np.ndarray) -> np.ndarray:
        """`qpos` (nq,) with each toe-less foot flat on a level floor, pointing where its shin points.

        Joint positions do not pose a foot without a toe joint (its hinges move no joint), so its
        sole is held level (yaw: the shin's turn of the rest foot direction ``DEFAULT_FOOT``), within
        the ankle's ranges. Joint positions are unchanged.
        """
        from scipy.spatial.transform import Rotation

        if not self._flat_feet:
            return qpos
        q = np.asarray(qpos, dtype=np.float64).copy()
        self.forward(q)
        rest = np.asarray(DEFAULT_FOOT, dtype=np.float64) / np.linalg.norm(DEFAULT_FOOT)
        for _, shin, adr, seq in self._flat_feet:
            R_shin = self.data.xmat[shin].reshape(3, 3)
            f = R_shin @ rest
            yaw = np.arctan2(f[1], f[0]) - np.arctan2(rest[1], rest[0])
            want = Rotation.from_rotvec([0.0, 0.0, yaw]).as_matrix()
            q[adr] = np.clip(_euler_in_range(Rotation.from_matrix(R_shin.T @ want), seq, self.lo[adr], self.hi[adr]),
                             self.lo[adr], self.hi[adr])
        return q

    def forward(self, qpos: np.ndarray) -> np.ndarray:
        """(J, 3) joint positions [m] at `qpos` (nq,)."""
        import mujoco

        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.xpos[self.body_ids].copy()

    def jacobian(self) -> np.ndarray:
        """(J, 3, nv) position Jacobians of the joint bodies at the last `forward` state."""
        d = self.data
        axis = d.xaxis[self.dof_jnt]  # (nv, 3)
        anchor = d.xanchor[self.dof_jnt]
        x = d.xpos[self.body_ids]  # (J, 3)
        r = x[:, None, :] - anchor[None, :, :]  # (J, nv, 3)
        ax, ay, az = axis[None, :, 0], axis[None, :, 1], axis[None, :, 2]
        rot = np.stack([ay * r[..., 2] - az * r[..., 1], az * r[..., 0] - ax * r[..., 2],
                        ax * r[..., 1] - ay * r[..., 0]], axis=-1)  # axis x r
        cols = np.where(self.is_slide[None, :, None], axis[None, :, :], rot)
        cols = cols * self.ancestor[:, :, None]
        return cols.transpose(0, 2, 1)

    def initial_qpos(self, target: np.ndarray) -> np.ndarray:
        """A starting qpos for a frame without a warm start: bone directions matched top-down.

        Walking the tree from the root, each body with 3 hinges is rotated so that its rest bones
        point along the target's (Kabsch over the children for the pelvis and the chest, the
        smallest rotation onto the one bone otherwise); its hinge angles are that rotation's Euler
        angles in the hinges' order, of the two Euler solutions the one closer to the joint ranges,
        clipped to them. Finger hinge chains start straight. From here Gauss-Newton is a local
        refinement: from the T-pose it can end in a wrong minimum (an arm twisted against its limits).

        Args:
          target: (J, 3) world joint positions [m] of the frame.
        """
        from scipy.spatial.transform import Rotation

        sk, m = self.geom.skeleton, self.model
        target = np.asarray(target, dtype=np.float64)
        offsets = self.geom.offsets
        q = np.zeros(m.nq)
        q[:3] = target[0]
        R_w = np.zeros((sk.num_joints, 3, 3))
        for j, p in enumerate(sk.parents):
            Rp = np.eye(3) if p < 0 else R_w[p]
            R_w[j] = Rp
            hinges = self._body_hinges[j]
            if hinges is None:
                continue
            adr, seq = hinges
            kids = [c for c in self._children[j] if np.linalg.norm(offsets[c]) > 1e-3]
            if not kids:
                continue
            dirs = target[kids] - target[j]
            if len(kids) >= 2 and np.linalg.matrix_rank(offsets[kids], tol=1e-3) >= 2:
                want = _kabsch(offsets[kids], dirs)
            else:
                c = max(kids, key=lambda k: np.linalg.norm(offsets[k]))
                want = _swing(Rp @ offsets[c], target[c] - target[j]) @ Rp
            local = Rotation.from_matrix(Rp.T @ want)
            ang = _euler_in_range(local, seq, self.lo[adr], self.hi[adr])
            q[adr] = ang
            R_w[j] = Rp @ Rotation.from_euler(seq, ang).as_matrix()
        return np.clip(q, self.lo, self.hi)


def _unwrap(q: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """`q` with its `mask`ed angles shifted by whole turns to lie within pi of `ref` (same pose)."""
    out = q.copy()
    out[mask] = ref[mask] + (q[mask] - ref[mask] + np.pi) % (2 * np.pi) - np.pi
    return out


def _kabsch(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(3, 3) rotation R minimizing sum |R src_i - dst_i|^2 over point pairs (K, 3)."""
    U, _, Vt = np.linalg.svd(src.T @ dst)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    return Vt.T @ np.diag([1.0, 1.0, d]) @ U.T


def _swing(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(3, 3) the smallest rotation turning direction `u` onto direction `v` (identity for zero vectors)."""
    nu, nv = np.linalg.norm(u), np.linalg.norm(v)
    if nu < 1e-9 or nv < 1e-9:
        return np.eye(3)
    u, v = u / nu, v / nv
    axis = np.cross(u, v)
    s, c = np.linalg.norm(axis), float(np.dot(u, v))
    if s < 1e-9:
        if c > 0:
            return np.eye(3)
        perp = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis, s = perp / np.linalg.norm(perp), 0.0
    else:
        axis = axis / s
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(axis * np.arctan2(s, c)).as_matrix()


def _euler_in_range(rot, seq: str, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(3,) intrinsic Euler angles of `rot` in `seq`, the solution of the two nearer to [lo, hi]."""
    import warnings

    with warnings.catch_warnings():  # gimbal lock: scipy picks one exact solution
        warnings.filterwarnings("ignore", "Gimbal lock", UserWarning)
        a = rot.as_euler(seq)
    b = np.array([a[0] + np.pi, np.pi - a[1], a[2] + np.pi])
    b = (b + np.pi) % (2 * np.pi) - np.pi
    viol = [np.sum(np.maximum(lo - x, 0) + np.maximum(x - hi, 0)) for x in (a, b)]
    return a if viol[0] <= viol[1] else b


def retarget(kin: PersonKinematics, targets: np.ndarray, *, config: RetargetConfig | None = None,
             qpos0: np.ndarray | None = None, touch=None, partner: np.ndarray | None = None,
             person: str = "reactor") -> RetargetResult:
    """Retargets joint positions (N, J, 3) [m] onto the humanoid of `kin`.

    Args:
      kin: the person's kinematic model.
      targets: (N, J, 3) world joint positions [m].
      qpos0: (nq,) start for the first frame, else :meth:`PersonKinematics.initial_qpos`.
      touch: the touch plan (see :func:`close_touches`), or None: plain retargeting.
      partner: (N, J, 3) the partner's joint positions as retargeted [m]; needed with `touch`.
      person: which of the plan's persons this one is (``"reactor"`` or ``"actor"``, :func:`hand_calls`).
    """
    config = config or RetargetConfig()
    with single_blas_thread():  # small matrices: BLAS threads only cost (remos_sim.physics.blas)
        res = _retarget(kin, targets, config, qpos0)
        if touch is None:
            return res
        if partner is None:
            raise InputError("contact-aware retargeting needs the partner's joint positions")
        return _close_touches(kin, res, np.asarray(targets, np.float64), np.asarray(partner, np.float64),
                              touch, config, person)


def _retarget(kin: PersonKinematics, targets: np.ndarray, config: RetargetConfig,
              qpos0: np.ndarray | None) -> RetargetResult:
    targets = np.asarray(targets, dtype=np.float64)
    sk = kin.geom.skeleton
    if targets.ndim != 3 or targets.shape[1:] != (sk.num_joints, 3):
        raise InputError(f"targets must have shape (N, {sk.num_joints}, 3), got {targets.shape}")
    N, nv = targets.shape[0], kin.model.nv
    w = np.where(np.asarray(sk.hand), config.hand_weight, 1.0)
    w[list(sk.ankles + sk.toes)] = config.foot_weight
    w = w[:, None].repeat(3, 1).reshape(-1)
    lam2 = config.damping**2
    qpos = np.zeros((N, kin.model.nq))
    pos = np.zeros_like(targets)
    q = kin.initial_qpos(targets[0]) if qpos0 is None else np.asarray(qpos0, dtype=np.float64).copy()
    eye = lam2 * np.eye(nv)

    def solve(q: np.ndarray, target: np.ndarray, iters: int) -> tuple[np.ndarray, np.ndarray, float]:
        """Gauss-Newton from `q`: (qpos, joint positions, mean joint error [m])."""
        for _ in range(iters):
            x = kin.forward(q)
            e = (target - x).reshape(-1)
            Jm = kin.jacobian().reshape(-1, nv)
            Jw = Jm * w[:, None]
            dq = np.linalg.solve(Jw.T @ Jm + eye, Jw.T @ e)
            q = np.clip(q + dq, kin.lo, kin.hi)
            if np.abs(dq).max() < config.tol:
                break
        x = kin.forward(q)
        return q, x, float(np.linalg.norm(x - target, axis=-1).mean())

    hinge = ~kin.is_slide
    floor = 0.0  # [m] the error a restart last ended at, lowered as the fit gets better
    for n in range(N):
        q_prev = q
        q, x, err = solve(q, targets[n], config.max_iters * (4 if n == 0 else 1))
        if (err - floor) * 1000.0 > config.restart_mm:  # the warm start ran into a wrong minimum: start afresh
            q2, x2, err2 = solve(kin.initial_qpos(targets[n]), targets[n], config.max_iters * 4)
            if n > 0:  # the root's unlimited hinges: the same pose nearest the previous frame
                q2 = _unwrap(q2, q_prev, kin.unlimited)
            jump = float(np.abs(q2 - q_prev)[hinge].max()) if n > 0 else 0.0
            lost = err * 1000.0 > LOST_FACTOR * config.restart_mm
            if err2 < err and (jump <= config.restart_max_jump or lost):
                q, x, err = q2, x2, err2
            floor = err
        floor = min(floor, err)
        q = kin.flatten_feet(q)
        qpos[n] = q
        pos[n] = x
    res = np.linalg.norm(pos - targets, axis=-1).mean(axis=-1) * 1000.0
    return RetargetResult(qpos, pos, res)


HAND_SIDES = ("left", "right")


def hand_calls(touch, num_frames: int, person: str = "reactor") -> list[tuple[str, np.ndarray, str]]:
    """The hand touches a plan calls for from `person` (``"reactor"`` or ``"actor"``): (side, (N,) weight
    in [0, 1], partner contact part) per pair with one of that person's hands.

    `touch` is a :class:`~remos_sim.guidance.seek.TouchPlan` (anything with ``pairs``
    ``"reactor:<part>|actor:<part>"`` and an (N, P) ``weight``) or a sequence of
    :class:`~remos_sim.physics.fidelity.PlannedContact` (a clip's planned contacts, either person's hand
    as the touching hand). A hand in a partner's hand is the reactor's call only: one of the two hands
    closes, so the two do not chase each other; the actor's hand is called for on the reactor's body.
    """
    if person not in PERSONS:
        raise InputError(f"person must be one of {', '.join(PERSONS)}, got {person!r}")
    partner = PERSONS[1 - PERSONS.index(person)]

    def call(mine: str, other: str) -> str | None:  # mine's hand side if it is called for, else None
        if not mine.endswith("_hand") or (person == "actor" and other.endswith("_hand")):
            return None
        return mine[: -len("_hand")]

    out = []
    if hasattr(touch, "pairs"):
        w = np.asarray(touch.weight, np.float64)
        if w.ndim != 2 or w.shape[1] != len(touch.pairs):
            raise InputError(f"touch plan: weight must be (N, {len(touch.pairs)}), got {w.shape}")
        if w.shape[0] != num_frames:
            raise InputError(f"touch plan covers {w.shape[0]} frames, the clip has {num_frames}")
        for k, pair in enumerate(touch.pairs):
            parts = dict(end.partition(":")[::2] for end in pair.split("|"))
            mine, other = parts.get(person, ""), parts.get(partner, "")
            side = call(mine, other)
            if side is not None and other in CONTACT_PARTS:
                out.append((side, np.clip(w[:, k], 0.0, 1.0), other))
        return out
    for c in touch:
        ends = dict(e.partition(":")[::2] for e in (c.hand, c.other))
        if set(ends) != set(PERSONS):
            continue
        side = call(ends[person], ends[partner])
        if side is None:
            continue
        w = np.zeros(num_frames)
        w[max(c.start, 0):min(c.end, num_frames)] = 1.0
        out.append((side, w, ends[partner]))
    return out


def _ramp(on: np.ndarray, frames: int) -> np.ndarray:
    """(N,) blend weight: 1 on, falling over the `frames` frames before and after each run of `on`
    (``1 - distance / (frames + 1)``), 0 further away. The closure is whole over a planned window, however
    short (a push lands in its first frame), and blends in and out beside it."""
    out = on.astype(np.float64)
    if frames <= 0 or not on.any():
        return out
    dist = np.abs(np.arange(len(on))[:, None] - np.flatnonzero(on)[None, :]).min(axis=1)
    return np.maximum(0.0, 1.0 - dist / (frames + 1.0))


def _widen(w: np.ndarray, frames: int) -> np.ndarray:
    """(N,) the largest of `w` within `frames` frames of each frame (the call's weight over its ramp)."""
    n = len(w)
    return np.max([w[np.clip(np.arange(n) + k, 0, n - 1)] for k in range(-frames, frames + 1)], axis=0)


def close_touches(kin: PersonKinematics, result: RetargetResult, targets: np.ndarray, partner: np.ndarray,
                  touch, config: RetargetConfig | None = None, *, person: str = "reactor") -> RetargetResult:
    """Contact-aware retargeting of a plain :func:`retarget` result (module doc).

    Args:
      kin: the person's kinematic model; result: its plain retargeting of `targets`.
      targets: (N, J, 3) the person's joint positions [m]; partner: (N, J, 3) the partner's as retargeted.
      touch: the touch plan (:func:`hand_calls`); person: which of its persons this one is
        (``"reactor"`` or ``"actor"``).
    """
    with single_blas_thread():
        return _close_touches(kin, result, np.asarray(targets, np.float64), np.asarray(partner, np.float64),
                              touch, config or RetargetConfig(), person)


def _close_touches(kin: PersonKinematics, result: RetargetResult, targets: np.ndarray, partner: np.ndarray,
                   touch, config: RetargetConfig, person: str = "reactor") -> RetargetResult:
    from remos_sim.capsules import segment_closest_points

    sk = kin.geom.skeleton
    N = result.qpos.shape[0]
    if targets.shape != result.positions.shape or partner.shape != targets.shape:
        raise InputError(f"contact-aware retargeting: targets and partner must be {result.positions.shape}, got "
                         f"{targets.shape} and {partner.shape}")
    calls = hand_calls(touch, N, person)
    if not calls or config.touch_weight <= 0:
        return result
    caps = body_capsules(sk)
    w_joint = np.where(np.asarray(sk.hand), config.hand_weight, 1.0)
    w_joint[list(sk.ankles + sk.toes)] = config.foot_weight
    qpos, pos = result.qpos.copy(), result.positions.copy()
    lam2 = config.damping**2
    pseg = caps.segments(partner)  # (N, C, 3) twice
    for side in HAND_SIDES:
        mine = [(w, part) for s_, w, part in calls if s_ == side]
        dofs = kin.arm_dofs(side)
        hand = np.asarray([i for i in contact_part_indices(caps, f"{side}_hand")
                           if caps.part[i] in ("hand", "finger")], np.int64)
        if not mine or len(dofs) == 0 or len(hand) == 0:
            continue
        blend = _ramp(np.max([w for w, _ in mine], axis=0) > 0, config.touch_ramp)
        mine = [(_widen(w, config.touch_ramp), part) for w, part in mine]  # called for over the ramp too
        weight = np.max([w for w, _ in mine], axis=0)
        moved = np.flatnonzero(kin.ancestor[:, dofs].any(axis=1))  # the joints these hinges move
        wj = w_joint[moved, None].repeat(3, 1).reshape(-1)
        eye = lam2 * np.eye(len(dofs))
        s0, s1, ra, rb = caps.s0[hand], caps.s1[hand], caps.a[hand], caps.b[hand]
        for n in np.flatnonzero(weight > 0):
            other = np.unique(np.concatenate([contact_part_indices(caps, part) for w, part in mine if w[n] > 0]))
            q0 = qpos[n].copy()
            q = q0.copy()
            reach = None
            for _ in range(config.max_iters * 2):
                x = kin.forward(q)
                Jm = kin.jacobian()  # (J, 3, nv)
                J_s = Jm[moved][:, :, dofs].reshape(-1, len(dofs))
                e = (targets[n, moved] - x[moved]).reshape(-1)
                A = (J_s * wj[:, None]).T @ J_s + eye
                b = (J_s * wj[:, None]).T @ e
                h0, h1 = caps.segments(x)
                sp, _, cp, cq = segment_closest_points(h0[hand][:, None], h1[hand][:, None], pseg[0][n][other][None],
                                                       pseg[1][n][other][None])  # (H, K)
                gap = np.linalg.norm(cp - cq, axis=-1)
                d = gap - caps.radius[hand, None] - caps.radius[None, other]
                k = d.argmin(axis=1)
                h_idx = np.arange(len(hand))
                d, g_, sp = d[h_idx, k], gap[h_idx, k], sp[h_idx, k]
                if reach is None:  # from the plain solution
                    reach, floor = d < config.touch_reach, np.minimum(d, -config.touch_press)
                # off the band [floor, -press]: short of the press depth, or sunk deeper than the plain pose was
                off = np.where(d > -config.touch_press, d + config.touch_press, np.minimum(d - floor, 0.0))
                act = np.flatnonzero(reach & (off != 0.0) & (g_ > 1e-9))
                if len(act):
                    u = (cp[act, k[act]] - cq[act, k[act]]) / g_[act, None]  # (A, 3) away from the partner
                    sig = s0[act] + sp[act] * (s1[act] - s0[act])  # along the capsule's bone
                    Jp = (1 - sig)[:, None, None] * Jm[ra[act]] + sig[:, None, None] * Jm[rb[act]]  # (A, 3, nv)
                    G = np.einsum("ai,aij->aj", u, Jp[:, :, dofs])  # (A, D_a) gradient of d
                    wt = config.touch_weight * weight[n]
                    A += wt * G.T @ G
                    b -= wt * G.T @ off[act]
                dq = np.linalg.solve(A, b)
                q[dofs] = np.clip(q[dofs] + dq, kin.lo[dofs], kin.hi[dofs])
                if np.abs(dq).max() < config.tol:
                    break
            q = q0 + blend[n] * (q - q0)
            qpos[n] = q
            pos[n] = kin.forward(q)
    res = np.linalg.norm(pos - targets, axis=-1).mean(axis=-1) * 1000.0
    return RetargetResult(qpos, pos, res)
