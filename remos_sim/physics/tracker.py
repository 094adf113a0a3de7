"""PD tracking of one or two humanoids toward retargeted motion, with contact-aware inverse dynamics.

Per control step (``control_hz``) and person:
  1. Targets ``q_ref, v_ref, a_ref`` come from a cubic spline through the retargeted qpos.
  2. The desired acceleration is ``a_ref`` on the joints and ``a_ref + kp (q_ref - q) + kd (v_ref - v)``
     on the six root coordinates (balance feedback).
  3. Contact-aware inverse dynamics: the root rows of ``M a_des + c = J_c^T f + w`` are solved for
     ground contact forces ``f`` in a friction pyramid (non-negative least squares over the pyramid
     edges, with a small regularizer), so the feet carry the body; what they cannot explain is the
     residual root wrench ``w`` (residual force control), bounded by actuator control ranges.
  4. Joint torques ``(M a_des + c - J_c^T f)`` are the feed-forward; stiff position actuators (implicit
     in ``implicitfast``) add the feedback toward ``q_ref``.
Without residual control ``w`` is dropped and falls are detected and reported. A step with NaN,
exploding velocities or ``mjWARN_BADQACC`` stops the run: ``unstable_frame`` is set and the remaining
frames repeat the last stable state.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Sequence

import numpy as np

from remos_sim.errors import InputError
from remos_sim.physics.blas import single_blas_thread
from remos_sim.physics.contacts import HAND_PARTS, ContactReader, ContactRecord
from remos_sim.physics.fidelity import clip_planned_contacts
from remos_sim.physics.mjcf import (
    BodyGeometry,
    HumanoidConfig,
    SceneConfig,
    build_scene,
    compile_scene,
    joint_torque_limits,
    person_geometry,
    person_layout,
    total_mass,
)
from remos_sim.physics.retarget import PersonKinematics, RetargetConfig, close_touches, retarget

GRAVITY = 9.81
TOUCH_MODES = ("planned", "none")  # track(touch=...): the clip's planned contacts, or plain retargeting


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrackConfig:
    """Tracker settings.

    Attributes:
      timestep: physics step [s] (rounded so a control period is a whole number of steps).
      control_hz: control rate [1/s] (rounded to a whole number of control steps per frame).
      residual: residual force control on each pelvis (bounded); False: none, falls are reported.
      residual_force_limit: bound of each residual force component, as a share of body weight.
      residual_torque_limit: bound of each residual torque component [N m per kg of body mass].
      root_kp, root_kd: balance feedback on the root coordinates [1/s^2], [1/s].
      inverse_dynamics: use the contact-aware inverse-dynamics feed-forward (else plain PD).
      friction_ff: friction coefficient assumed in the feed-forward's force pyramid (below the real one).
      force_reg: regularizer on the feed-forward contact forces (relative).
      kp_scale: factor on the joint PD stiffness.
      max_qvel: a generalized velocity above this [rad/s or m/s] counts as unstable.
      fall_distance: a frame whose mean joint deviation exceeds this [m] is a fall (and not tracked).
      hand_contact_margin: a hand or finger capsule within this distance [m] of the other person's
        capsules is recorded as a (near) contact with negative depth and no force
        (:class:`~remos_sim.physics.contacts.ContactReader`); 0 records overlaps only.
      torque_limit_scale: factor on the joint torque bounds of the feed-forward
        (:func:`~remos_sim.physics.mjcf.joint_torque_limits`: human peak torques by joint group, scaled by
        mass); an infeasible target then makes the humanoid lag or fall instead of blowing up.
      touch: ``"none"``: plain retargeting; ``"planned"``: :func:`track` retargets the reactor
        contact-aware onto the actor where the clip plans contacts (``meta["contacts"]``,
        :func:`~remos_sim.physics.retarget.close_touches`); :func:`track_arrays` takes the plan itself.
      humanoid: how the humanoids are built; retarget: retargeting settings.
    """

    timestep: float = 1.0 / 240.0
    control_hz: float = 60.0
    residual: bool = True
    residual_force_limit: float = 0.6
    residual_torque_limit: float = 2.0
    root_kp: float = 200.0
    root_kd: float = 20.0
    root_feedback_limit: float = 40.0
    inverse_dynamics: bool = True
    friction_ff: float = 0.7
    force_reg: float = 1e-3
    kp_scale: float = 1.0
    max_qvel: float = 300.0
    fall_distance: float = 0.5
    hand_contact_margin: float = 0.01
    torque_limit_scale: float = 1.0
    touch: str = "none"
    humanoid: HumanoidConfig = dataclasses.field(default_factory=HumanoidConfig)
    retarget: RetargetConfig = dataclasses.field(default_factory=RetargetConfig)

    def __post_init__(self) -> None:
        if not 0 < self.timestep <= 0.1:
            raise InputError(f"timestep must be in (0, 0.1] s, got {self.timestep}")
        if not 1 <= self.control_hz <= 2000:
            raise InputError(f"control_hz must be in [1, 2000], got {self.control_hz}")
        if self.residual_force_limit < 0 or self.residual_torque_limit < 0:
            raise InputError("residual limits must be non-negative")
        if self.kp_scale <= 0 or self.max_qvel <= 0 or self.fall_distance <= 0 or self.torque_limit_scale <= 0:
            raise InputError("kp_scale, max_qvel, fall_distance and torque_limit_scale must be positive")
        if not 0 <= self.hand_contact_margin <= 0.05:
            raise InputError(f"hand_contact_margin must be in [0, 0.05] m, got {self.hand_contact_margin}")
        if self.touch not in TOUCH_MODES:
            raise InputError(f"touch must be one of {', '.join(TOUCH_MODES)}, got {self.touch!r}")


@dataclasses.dataclass(frozen=True, eq=False)
class TrackResult:
    """The outcome of tracking one clip (P = 1 or 2 persons, actor first).

    Attributes:
      sim_positions: (P, N, J, 3) simulated joint positions [m].
      qpos: (P, N, nq_p) simulated generalized positions.
      target_qpos: (P, N, nq_p) retargeted targets; target_positions: (P, N, J, 3) model joints there [m].
      input_positions: (P, N, J, 3) the tracked input joint positions [m].
      retarget_residual_mm: (P, N) mean joint distance of the retargeted model to the input [mm].
      residual_wrench: (P, N, 6) residual root force [N] and torque [N m] (world) per frame.
      contacts: the recorded contacts.
      unstable_frame: first unstable frame, -1 if stable. fall_frame: (P,) first fall frame, -1 if none.
      mass: (P,) body masses [kg]. scene_xml: the MJCF of the scene. fps: frame rate [1/s].
      sim_seconds, wall_seconds: simulated time and wall time of the simulation loop [s].
      config: the settings used.
    """

    sim_positions: np.ndarray
    qpos: np.ndarray
    target_qpos: np.ndarray
    target_positions: np.ndarray
    input_positions: np.ndarray
    retarget_residual_mm: np.ndarray
    residual_wrench: np.ndarray
    contacts: ContactRecord
    unstable_frame: int
    fall_frame: np.ndarray
    mass: np.ndarray
    scene_xml: str
    fps: float
    sim_seconds: float
    wall_seconds: float
    config: TrackConfig

    @property
    def num_persons(self) -> int:
        return int(self.sim_positions.shape[0])

    @property
    def tracking_error_mm(self) -> np.ndarray:
        """(P, N) mean joint distance of the simulation to the input [mm]."""
        return np.linalg.norm(self.sim_positions - self.input_positions, axis=-1).mean(axis=-1) * 1000.0


def _spline(qpos: np.ndarray, fps: float):
    from scipy.interpolate import CubicSpline

    t = np.arange(len(qpos)) / fps
    if len(qpos) < 2:
        qpos = np.concatenate([qpos, qpos])
        t = np.array([0.0, 1.0 / fps])
    return CubicSpline(t, qpos, axis=0, bc_type="natural" if len(qpos) > 2 else "not-a-knot")


class _Person:
    """One humanoid's indices and targets inside the scene."""

    def __init__(self, model, index: int, geom: BodyGeometry, target_qpos: np.ndarray, fps: float, *,
                 finger_scale: float = 1.0) -> None:
        import mujoco

        self.layout = person_layout(model, index, geom.skeleton)
        self.a0, self.a1 = self.layout.qpos_adr
        self.spline = _spline(target_qpos, fps)
        self.dspline = self.spline.derivative(1)
        self.ddspline = self.spline.derivative(2)
        self.root = self.layout.root_dofs - self.a0  # local dof indices of the root
        self.joints = self.layout.joint_dofs - self.a0
        self.kv = model.actuator_biasprm[self.layout.actuator_ids, 2] * -1.0
        # (D,) [N m], scaled by the tracker
        self.tau_max = joint_torque_limits(model, self.layout, geom.skeleton, finger_scale=finger_scale)
        self.weight = self.layout.mass * GRAVITY
        geoms = set(self.layout.geom_ids.tolist())
        self.geoms = geoms
        self.edges = None  # friction pyramid of the ground normal, set by the tracker
        self.nnls_lhs: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # per edge count: NNLS matrix and rhs
        self.is_mine = np.zeros(model.ngeom, dtype=bool)
        self.is_mine[list(geoms)] = True
        self.body_of_geom = np.asarray(model.geom_bodyid)
        rot = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{self.layout.prefix}root_{a}")
               for a in ("yaw", "tilt_x", "tilt_y")]
        self.rot_jnt = np.array(rot)


def _pyramid(normal: np.ndarray, mu: float) -> np.ndarray:
    """(3, 4) edges of a friction pyramid around a unit normal."""
    t1 = np.cross(normal, [1.0, 0.0, 0.0])
    if np.linalg.norm(t1) < 1e-6:
        t1 = np.cross(normal, [0.0, 1.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(normal, t1)
    e = np.stack([normal + mu * t1, normal - mu * t1, normal + mu * t2, normal - mu * t2], axis=1)
    return e / np.linalg.norm(e, axis=0)


def _feedforward(m, d, pp: _Person, k: int, M: np.ndarray, cfg: TrackConfig, ground_geom: int,
                 jac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(joint torques (D,), residual root generalized force (6,)) for person `pp` at control step `k`."""
    import mujoco
    from scipy.optimize import nnls

    a0, a1 = pp.a0, pp.a1
    q, v = d.qpos[a0:a1], d.qvel[a0:a1]
    q_ref, v_ref, a_ref = pp.q_ref[k], pp.v_ref[k], pp.a_ref[k]
    a_des = a_ref.copy()
    r = pp.root
    fb = cfg.root_kp * (q_ref[r] - q[r]) + cfg.root_kd * (v_ref[r] - v[r])
    a_des[r] += np.clip(fb, -cfg.root_feedback_limit, cfg.root_feedback_limit)
    tau = M[a0:a1, a0:a1] @ a_des + d.qfrc_bias[a0:a1]
    if not cfg.inverse_dynamics:
        return np.zeros(len(pp.joints)), tau[r]
    cols = []
    ncon = d.ncon
    if ncon:
        geom = d.contact.geom[:ncon]
        active = d.contact.exclude[:ncon] == 0  # not the detect-only near contacts of the hands
        mine = np.flatnonzero((((geom[:, 0] == ground_geom) & pp.is_mine[geom[:, 1]])
                               | ((geom[:, 1] == ground_geom) & pp.is_mine[geom[:, 0]])) & active)
        if len(mine):
            pos = d.contact.pos[:ncon]
            edges = pp.edges
            for i in mine:
                g = int(geom[i, 1] if geom[i, 0] == ground_geom else geom[i, 0])
                mujoco.mj_jac(m, d, jac, None, pos[i], int(pp.body_of_geom[g]))
                cols.append(jac[:, a0:a1].T @ edges)  # (nv_p, 4)
    if not cols:
        return np.clip(tau[pp.joints], -pp.tau_max, pp.tau_max), tau[r]
    A = np.concatenate(cols, axis=1)  # (nv_p, 4K) generalized force per unit edge force
    scale = pp.weight
    E = A.shape[1]
    lhs = pp.nnls_lhs.get(E)
    if lhs is None:  # [A_root; sqrt(reg) I] and its right-hand side, reused while the contact count holds
        lhs = pp.nnls_lhs[E] = (np.zeros((6 + E, E)), np.zeros(6 + E))
        lhs[0][6:] = np.sqrt(cfg.force_reg) * np.eye(E)
    lhs[0][:6] = A[r]
    lhs[1][:6] = tau[r] / scale
    beta, _ = nnls(lhs[0], lhs[1], maxiter=200)
    tau = tau - A @ (beta * scale)
    return np.clip(tau[pp.joints], -pp.tau_max, pp.tau_max), tau[r]


def _world_wrench(d, pp: _Person, g_root: np.ndarray) -> np.ndarray:
    """(6,) world force [N] and torque [N m] at the pelvis from the root's generalized force."""
    axes = d.xaxis[pp.rot_jnt]  # (3, 3) rows: world axes of yaw, tilt_x, tilt_y
    try:
        torque = np.linalg.solve(axes, g_root[3:])
    except np.linalg.LinAlgError:  # the root tilt at 90 degrees
        torque = np.linalg.lstsq(axes, g_root[3:], rcond=None)[0]
    return np.concatenate([g_root[:3], torque])


def _hand_pairs(m, pps: Sequence[_Person], kinds: dict[int, str]) -> np.ndarray:
    """(K, 2) geom pairs (a hand or finger capsule of one person, a capsule of the other) for near contacts."""
    import mujoco

    if len(pps) < 2:
        return np.zeros((0, 2), np.int64)
    caps = [[int(g) for g in pp.layout.geom_ids if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX] for pp in pps]
    out = []
    for i in range(2):
        hands = [g for g in caps[i] if kinds.get(g, "") in HAND_PARTS]
        out += [(h, o) for h in hands for o in caps[1 - i]]
    return np.asarray(out, dtype=np.int64).reshape(-1, 2)


def _unstable(d, max_qvel: float, badqacc0: int) -> bool:
    import mujoco

    # one reduction each: a NaN fails `<=`, an infinity makes the sum non-finite
    if not np.abs(d.qvel).max() <= max_qvel or not np.isfinite(d.qpos.sum()):
        return True
    return d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > badqacc0


def track_arrays(persons: Sequence[np.ndarray], skeleton, fps: float, config: TrackConfig | None = None, *,
                 touch=None) -> TrackResult:
    """Tracks one or two persons' joint positions (N, J, 3) [m] at `fps` (see the module doc).

    `touch`: the touch plan (a :class:`~remos_sim.guidance.seek.TouchPlan` or a clip's planned
    contacts, :func:`~remos_sim.physics.retarget.hand_calls`): both persons are retargeted contact-aware
    (:func:`~remos_sim.physics.retarget.close_touches`), the reactor's hands onto the actor as retargeted,
    then the actor's hands onto the reactor's body as closed, so a hand the kinematics leaves short of the
    partner closes onto it (a push lands, a hand rests on the shoulder). None (the default): plain
    retargeting.
    Runs with one BLAS thread (:mod:`remos_sim.physics.blas`): the matrices are small.
    """
    import scipy.interpolate  # noqa: F401  (load scipy's BLAS before limiting its threads)
    import scipy.optimize  # noqa: F401

    with single_blas_thread():
        return _track_arrays(persons, skeleton, fps, config, touch)


_RETARGETED: dict[tuple, tuple] = {}
_RETARGETED_LOCK = threading.Lock()


def _retargeted(person: np.ndarray, skeleton, cfg: TrackConfig):
    """(BodyGeometry, RetargetResult) of one person's (N, J, 3) float64 joints, kept for the last few
    persons: a clip tracked again (the actor of every sample, in evaluation and in contact guidance)
    is retargeted once. The cached arrays are read-only."""
    key = (person.shape, hash(person.tobytes()), skeleton.name, skeleton.joint_names, cfg.humanoid, cfg.retarget)
    with _RETARGETED_LOCK:
        hit = _RETARGETED.get(key)
    if hit is not None:
        return hit
    geom = person_geometry(skeleton, person, config=cfg.humanoid)
    res = retarget(PersonKinematics(geom, cfg.humanoid), person, config=cfg.retarget)
    for a in (geom.offsets, geom.ankle_height, res.qpos, res.positions, res.residual_mm):
        a.flags.writeable = False
    with _RETARGETED_LOCK:
        if len(_RETARGETED) >= 8:
            _RETARGETED.pop(next(iter(_RETARGETED)))  # the oldest
        _RETARGETED[key] = (geom, res)
    return geom, res


def _track_arrays(persons: Sequence[np.ndarray], skeleton, fps: float, config: TrackConfig | None,
                  touch=None) -> TrackResult:
    import mujoco

    cfg = config or TrackConfig()
    if not 1 <= len(persons) <= 2:
        raise InputError(f"track takes one or two persons, got {len(persons)}")
    persons = [np.asarray(p, dtype=np.float64) for p in persons]
    N = persons[0].shape[0]
    if N < 2:
        raise InputError(f"a clip to track needs at least 2 frames, got {N}")
    geoms, rets = (list(v) for v in zip(*(_retargeted(p, skeleton, cfg) for p in persons), strict=True))
    if touch is not None and len(persons) == 2:  # contact-aware: the reactor's hands onto the actor, then the actor's
        rets[1] = close_touches(PersonKinematics(geoms[1], cfg.humanoid), rets[1], persons[1], rets[0].positions,
                                touch, cfg.retarget, person="reactor")
        rets[0] = close_touches(PersonKinematics(geoms[0], cfg.humanoid), rets[0], persons[0], rets[1].positions,
                                touch, cfg.retarget, person="actor")
    # control and physics steps that fit whole into a frame
    k_ctrl = max(1, round(cfg.control_hz / fps))
    T = 1.0 / (fps * k_ctrl)
    nsub = max(1, round(T / cfg.timestep))
    dt = T / nsub
    limits = None
    if cfg.residual:
        masses = [total_mass(g, cfg.humanoid) for g in geoms]
        limits = [(cfg.residual_force_limit * mk * GRAVITY, cfg.residual_torque_limit * mk) for mk in masses]
    humanoid = dataclasses.replace(cfg.humanoid, kp_scale=cfg.humanoid.kp_scale * cfg.kp_scale)
    scene = SceneConfig(timestep=dt, humanoid=humanoid)
    xml, m = compile_scene(build_scene(geoms, scene, residual_limits=limits))
    d = mujoco.MjData(m)
    pps = [_Person(m, i, g, r.qpos, fps, finger_scale=humanoid.finger_kp_scale)
           for i, (g, r) in enumerate(zip(geoms, rets, strict=True))]
    for pp in pps:
        pp.tau_max = pp.tau_max * cfg.torque_limit_scale
    ground = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    parts, kinds = {}, {}
    for pp in pps:
        from remos_sim.capsules import body_capsules

        caps = body_capsules(skeleton)
        kind_of = dict(zip(caps.names, caps.part, strict=True))
        for g, name in zip(pp.layout.geom_ids, pp.layout.geom_part, strict=True):
            parts[int(g)] = pp.layout.prefix[:-1] + ":" + name
            kinds[int(g)] = kind_of.get(name, "")
    parts[ground] = "ground"
    reader = ContactReader(m, parts, kinds, near_pairs=_hand_pairs(m, pps, kinds), near_margin=cfg.hand_contact_margin)
    # initial state: the first targets
    t_ctrl = np.arange((N - 1) * k_ctrl + 2) * T
    for pp in pps:
        pp.q_ref, pp.v_ref, pp.a_ref = pp.spline(t_ctrl), pp.dspline(t_ctrl), pp.ddspline(t_ctrl)
        pp.edges = _pyramid(np.array([0.0, 0.0, 1.0]), cfg.friction_ff)  # the ground plane's normal
        d.qpos[pp.a0:pp.a1] = pp.q_ref[0]
        d.qvel[pp.a0:pp.a1] = pp.v_ref[0]
    mujoco.mj_forward(m, d)
    P = len(pps)
    J = skeleton.num_joints
    qpos_out = np.zeros((P, N, pps[0].a1 - pps[0].a0))
    sim_pos = np.zeros((P, N, J, 3))
    wrench = np.zeros((P, N, 6))
    records = []
    M = np.zeros((m.nv, m.nv))
    jac = np.zeros((3, m.nv))
    unstable = -1
    badqacc0 = d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number

    def record(n: int) -> None:
        records.append(reader.read(d, n))  # the frame's substeps (frame 0: the initial collision pass)
        mujoco.mj_kinematics(m, d)  # joint positions of the current qpos (mj_step leaves the previous)
        for i, pp in enumerate(pps):
            qpos_out[i, n] = d.qpos[pp.a0:pp.a1]
            sim_pos[i, n] = d.xpos[pp.layout.body_ids]

    record(0)
    t = 0.0
    k = 0
    wall0 = time.perf_counter()
    for n in range(1, N):
        ok = True
        acc = np.zeros((P, 6))
        for _ in range(k_ctrl):
            mujoco.mj_fullM(m, d, M)
            for i, pp in enumerate(pps):
                tau, w = _feedforward(m, d, pp, k, M, cfg, ground, jac)
                d.ctrl[pp.layout.actuator_ids] = pp.q_ref[k + 1, pp.joints]
                d.qfrc_applied[pp.layout.joint_dofs] = tau + pp.kv * pp.v_ref[k + 1, pp.joints]
                ra = pp.layout.root_actuator_ids
                if len(ra):
                    d.ctrl[ra] = np.clip(w, m.actuator_ctrlrange[ra, 0], m.actuator_ctrlrange[ra, 1])
                    acc[i] += _world_wrench(d, pp, d.ctrl[ra])
            for _ in range(nsub):  # one step at a time: the frame's contact forces are a substep mean
                mujoco.mj_step(m, d)
                reader.accumulate(d)
            t += T
            k += 1
            if _unstable(d, cfg.max_qvel, badqacc0):
                ok = False
                break
        if not ok:
            unstable = n
            break
        wrench[:, n] = acc / k_ctrl
        record(n)
    wall = time.perf_counter() - wall0
    if unstable >= 0:  # repeat the last stable frame
        qpos_out[:, unstable:] = qpos_out[:, unstable - 1 : unstable]
        sim_pos[:, unstable:] = sim_pos[:, unstable - 1 : unstable]
    inputs = np.stack(persons)
    err = np.linalg.norm(sim_pos - inputs, axis=-1).mean(axis=-1)
    fall = np.array([int(np.flatnonzero(e > cfg.fall_distance)[0]) if (e > cfg.fall_distance).any() else -1
                     for e in err])
    return TrackResult(
        sim_positions=sim_pos, qpos=qpos_out, target_qpos=np.stack([r.qpos for r in rets]),
        target_positions=np.stack([r.positions for r in rets]), input_positions=inputs,
        retarget_residual_mm=np.stack([r.residual_mm for r in rets]), residual_wrench=wrench,
        contacts=ContactRecord.concat(records), unstable_frame=int(unstable), fall_frame=fall,
        mass=np.array([pp.layout.mass for pp in pps]), scene_xml=xml, fps=float(fps),
        sim_seconds=float(t), wall_seconds=float(wall), config=cfg,
    )  # fmt: skip


def track(clip, config: TrackConfig | None = None, *, sample: int | None = None, touch=None) -> TrackResult:
    """Tracks a :class:`~remos_sim.motion.clip.PairClip`: the actor and, where present, the reactor
    (or reactor sample `sample` of ``reactor_samples``).

    `touch`: ``"planned"`` (the clip's planned contacts, ``meta["contacts"]``; none planned: plain
    retargeting), ``"none"`` or a touch plan (:func:`track_arrays`); None: ``config.touch``.
    """
    persons = [clip.actor]
    if sample is not None:
        if clip.reactor_samples is None or not 0 <= sample < len(clip.reactor_samples):
            have = 0 if clip.reactor_samples is None else len(clip.reactor_samples)
            raise InputError(f"sample {sample} asked for, but the clip holds {have} reactor samples")
        persons.append(clip.reactor_samples[sample])
    elif clip.reactor is not None:
        persons.append(clip.reactor)
    if touch is None:
        touch = (config or TrackConfig()).touch
    if isinstance(touch, str):
        if touch not in TOUCH_MODES:
            raise InputError(f"touch must be one of {', '.join(TOUCH_MODES)} or a touch plan, got {touch!r}")
        touch = (clip_planned_contacts(clip) or None) if touch == "planned" else None
    return track_arrays(persons, clip.skeleton, clip.fps, config, touch=touch)


def _track_one(args):
    clip, config, touch = args
    return track(clip, config, touch=touch)


def track_batch(clips: Sequence, config: TrackConfig | None = None, *, threads: int = 2,
                processes: bool = True, touch=None) -> list[TrackResult]:
    """Tracks many clips on `threads` workers, results in the order of `clips` (`touch`: as :func:`track`'s,
    for every clip).

    Processes by default: each worker tracks whole clips (only the clip goes in and the result comes
    back), forked where the platform allows so workers start warm; the per-step control is Python and
    holds the GIL, so ``processes=False`` (threads) does not scale. Every worker runs with one BLAS
    thread (:mod:`remos_sim.physics.blas`).
    """
    if threads <= 1 or len(clips) <= 1:
        return [track(c, config, touch=touch) for c in clips]
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

    jobs = [(c, config, touch) for c in clips]
    if not processes:
        with ThreadPoolExecutor(max_workers=threads) as ex:
            return list(ex.map(_track_one, jobs))
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    with ProcessPoolExecutor(max_workers=min(threads, len(clips)), mp_context=ctx) as ex:
        return list(ex.map(_track_one, jobs))
