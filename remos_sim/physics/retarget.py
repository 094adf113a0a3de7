"""Retargeting: world joint positions to a humanoid's ``qpos`` by damped least squares.

Per frame, the joint positions of the model's bodies are pulled onto the targets by Gauss-Newton steps
``dq = (J^T J + lambda^2 I)^-1 J^T e`` with the analytical position Jacobian of every body
(``a_d x (x_b - p_d)`` for a hinge with world axis ``a_d`` through ``p_d``, ``a_d`` for a slide, the
same as ``mj_jacBody``), projected onto the joint ranges, warm-started from the previous frame.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from remos_sim.errors import InputError
from remos_sim.physics.mjcf import BodyGeometry, HumanoidConfig, build_scene, compile_scene, person_layout


@dataclasses.dataclass(frozen=True, kw_only=True)
class RetargetConfig:
    """Damped least squares settings.

    Attributes:
      damping: lambda [m]: regularizes the step where the Jacobian is rank deficient.
      max_iters: Gauss-Newton steps per frame (the first frame gets four times as many).
      tol: stop once the largest step is below this [rad or m].
      hand_weight: weight of finger joints relative to body joints.
    """

    damping: float = 0.02
    max_iters: int = 12
    tol: float = 1e-5
    hand_weight: float = 1.0

    def __post_init__(self) -> None:
        if self.damping <= 0 or self.max_iters < 1 or self.tol <= 0:
            raise InputError("damping and tol must be positive, max_iters at least 1")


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
        self.lo = np.where(m.jnt_limited[self.dof_jnt] > 0, m.jnt_range[self.dof_jnt, 0], -np.inf)
        self.hi = np.where(m.jnt_limited[self.dof_jnt] > 0, m.jnt_range[self.dof_jnt, 1], np.inf)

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
        """A starting qpos for a first frame: root on the pelvis target, yaw from the hips."""
        sk = self.geom.skeleton
        q = np.zeros(self.model.nq)
        q[:3] = target[0]
        hips = [i for i, n in enumerate(sk.joint_names) if "hip" in n.lower() or "upleg" in n.lower()]
        if len(hips) >= 2:
            left = [h for h in hips if sk.mirror[h] != h and "left" in sk.joint_names[h].lower()]
            h0 = left[0] if left else hips[0]
            v = target[h0] - target[sk.mirror[h0]]
            rest = self.geom.rest_positions
            r = rest[h0] - rest[sk.mirror[h0]]
            q[3] = np.arctan2(v[1], v[0]) - np.arctan2(r[1], r[0])
        return np.clip(q, self.lo, self.hi)


def retarget(kin: PersonKinematics, targets: np.ndarray, *, config: RetargetConfig | None = None,
             qpos0: np.ndarray | None = None) -> RetargetResult:
    """Retargets joint positions (N, J, 3) [m] onto the humanoid of `kin`.

    Args:
      kin: the person's kinematic model.
      targets: (N, J, 3) world joint positions [m].
      qpos0: (nq,) start for the first frame, else :meth:`PersonKinematics.initial_qpos`.
    """
    config = config or RetargetConfig()
    targets = np.asarray(targets, dtype=np.float64)
    sk = kin.geom.skeleton
    if targets.ndim != 3 or targets.shape[1:] != (sk.num_joints, 3):
        raise InputError(f"targets must have shape (N, {sk.num_joints}, 3), got {targets.shape}")
    N, nv = targets.shape[0], kin.model.nv
    w = np.where(np.asarray(sk.hand), config.hand_weight, 1.0)[:, None].repeat(3, 1).reshape(-1)
    lam2 = config.damping**2
    qpos = np.zeros((N, kin.model.nq))
    pos = np.zeros_like(targets)
    q = kin.initial_qpos(targets[0]) if qpos0 is None else np.asarray(qpos0, dtype=np.float64).copy()
    for n in range(N):
        iters = config.max_iters * (4 if n == 0 else 1)
        for _ in range(iters):
            x = kin.forward(q)
            e = (targets[n] - x).reshape(-1)
            Jm = kin.jacobian().reshape(-1, nv)
            Jw = Jm * w[:, None]
            dq = np.linalg.solve(Jw.T @ Jm + lam2 * np.eye(nv), Jw.T @ e)
            q = np.clip(q + dq, kin.lo, kin.hi)
            if np.abs(dq).max() < config.tol:
                break
        qpos[n] = q
        pos[n] = kin.forward(q)
    res = np.linalg.norm(pos - targets, axis=-1).mean(axis=-1) * 1000.0
    return RetargetResult(qpos, pos, res)
