"""Batched PD tracking on MuJoCo Warp (``mujoco_warp``): many clips as the worlds of one batch.

Each clip is retargeted on the CPU (:func:`remos_sim.physics.retarget.retarget`, as the C tracker does)
and gets its own compiled scene (bone lengths, masses and PD gains differ per clip). Clips that share
a topology (skeleton, number of persons, residual actuators on or off) and a frame rate are stacked
into one MuJoCo Warp model whose per-world fields (``body_pos``, ``body_mass``, ``geom_size``,
``actuator_gainprm``, ...) hold each clip's values; every other field must be equal (it is, for
clips of one skeleton) and is checked.

The controller is the C tracker's (:mod:`remos_sim.physics.tracker`) with ``inverse_dynamics=False``,
run on the device for all worlds at once, per control step:
  1. ``a_des = a_ref`` on the joints and ``a_ref + kp (q_ref - q) + kd (v_ref - v)`` on the six root
     coordinates (balance feedback);
  2. the residual root generalized force is the root rows of ``M a_des + c`` (``mujoco_warp.mul_m``
     and ``qfrc_bias``), clipped to the residual actuators' control range;
  3. the joint position actuators get ``q_ref`` and ``qfrc_applied`` adds ``kv v_ref`` on the joints.
The contact-aware inverse-dynamics feed-forward of the C tracker (a per-contact NNLS over friction
pyramids) is not ported: it is a small, branchy per-contact solve that the batch does without.
Compare the batch with ``TrackConfig(inverse_dynamics=False)`` on MuJoCo C (tests/test_mjwarp.py).

Differences from the C tracker, all documented in :class:`MjwarpConfig` and the notes:
  - float32 on the device (MuJoCo C runs float64);
  - instability (NaN, ``|qvel| > max_qvel``) is checked once per frame, not per control step, and
    ``mjWARN_BADQACC`` is not available; an unstable world is frozen at its last stable state while
    the other worlds go on;
  - ``wall_seconds`` of each result is the wall time of the whole batch loop.

Results are :class:`~remos_sim.physics.tracker.TrackResult` objects, so SIM.npz and STATS.json are
written by the same :mod:`remos_sim.physics.simfile` functions as for the C tracker.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import numpy as np

from remos_sim.errors import InputError, SimulationError
from remos_sim.physics.contacts import ContactReader, ContactRecord, empty_record
from remos_sim.physics.mjcf import (
    SceneConfig,
    build_scene,
    compile_scene,
    person_geometry,
    person_layout,
    total_mass,
)
from remos_sim.physics.retarget import PersonKinematics, retarget
from remos_sim.physics.tracker import GRAVITY, TrackConfig, TrackResult

_ORDER = {"actor": 0, "reactor": 1, "ground": 2}
# Model fields without a per-world dimension that may differ between clips because MuJoCo Warp reads them
# only in features these scenes leave off (dof_length: island sleeping; bvh_child, bvh_nodeid: the
# bounding-volume tree of MuJoCo 4.1, which MuJoCo Warp reads only for flex collisions, and the scenes
# have no flex; bvh_aabb: that tree's static boxes, put on the device since MuJoCo Warp 4.2, read only by
# mesh SDF collisions, and the scenes have no mesh).
_UNBATCHED_UNUSED = frozenset({"dof_length", "bvh_child", "bvh_nodeid", "bvh_aabb"})


@dataclasses.dataclass(frozen=True, kw_only=True)
class MjwarpConfig:
    """Settings of the MuJoCo Warp batch.

    Attributes:
      device: Warp device (``"cpu"``, ``"cuda:0"``); None: the first CUDA device, else the CPU.
      nconmax: contacts allocated per world (all worlds share one pool of ``nconmax * nworld``).
      njmax: constraint rows allocated per world.
      max_worlds: clips per batch at most (a longer list runs as several batches).
      record_contacts: read the contacts of every frame (device -> host copy per frame): MuJoCo's
        contacts of the frame's last substep (``force_max`` = ``force``; no near contacts, unlike the C
        tracker's substep means).
    """

    device: str | None = None
    nconmax: int = 128
    njmax: int = 1024
    max_worlds: int = 4096
    record_contacts: bool = True

    def __post_init__(self) -> None:
        if self.nconmax < 1 or self.njmax < 1 or self.max_worlds < 1:
            raise InputError(f"nconmax, njmax and max_worlds must be >= 1, got {self.nconmax}, {self.njmax}, "
                             f"{self.max_worlds}")


def _import_warp():
    try:
        import mujoco_warp as mjw
        import warp as wp
    except ImportError as e:
        raise InputError(f"the mjwarp backend needs the packages warp-lang and mujoco-warp "
                         f"(pip install 'remos-sim[scale]'); import failed: {e}") from None
    wp.config.quiet = True  # warp < 1.19
    if hasattr(wp, "LOG_WARNING"):  # warp >= 1.19: module-load lines are INFO messages on stdout
        wp.config.log_level = wp.LOG_WARNING
    return wp, mjw


def resolve_device(device: str | None) -> str:
    """The Warp device to run on: `device`, else ``cuda:0`` where a CUDA device exists, else ``cpu``."""
    wp, _ = _import_warp()
    if device is not None:
        try:
            wp.get_device(device)
        except (RuntimeError, ValueError) as e:
            raise InputError(f"Warp device {device!r} is not available here ({e})") from None
        return device
    return "cuda:0" if wp.get_cuda_device_count() > 0 else "cpu"


def batch_model(models: Sequence, *, device: str):
    """One ``mujoco_warp.Model`` for the worlds of `models` (MjModels of one topology).

    Fields with a per-world leading dimension (``*`` in ``mujoco_warp.Model``) take each model's
    values where they differ; all other fields must agree.

    Raises:
      InputError: the models differ in a field that cannot differ per world.
    """
    wp, mjw = _import_warp()
    from mujoco_warp._src import types, warp_util

    with wp.ScopedDevice(device):
        puts = [mjw.put_model(m) for m in models]
    base = puts[0]
    if len(puts) == 1:
        return base

    def merge(obj_cls, objs, where: str):
        out = objs[0]
        for f in dataclasses.fields(obj_cls):
            vals = [getattr(o, f.name) for o in objs]
            if dataclasses.is_dataclass(f.type) or (isinstance(f.type, type) and dataclasses.is_dataclass(f.type)):
                merge(f.type, vals, f"{where}{f.name}.")
                continue
            if not isinstance(vals[0], wp.array):
                continue
            arrs = [v.numpy() for v in vals]
            if all(a.shape == arrs[0].shape and np.array_equal(a, arrs[0], equal_nan=True) for a in arrs[1:]):
                continue
            shape = getattr(f.type, "shape", ())
            if not (warp_util.is_array_spec(f.type) and shape and shape[0] == "*"):
                if f.name not in _UNBATCHED_UNUSED:
                    fixed.append(where + f.name)
                continue
            with wp.ScopedDevice(device):
                setattr(out, f.name, wp.array(np.concatenate(arrs, axis=0), dtype=vals[0].dtype))
        return out

    fixed: list[str] = []
    merge(types.Option, [p.opt for p in puts], "opt.")
    out = merge(types.Model, puts, "")
    if fixed:
        raise InputError(f"the clips of one mjwarp batch must share a scene structure; they differ in "
                         f"{', '.join(fixed)}, which MuJoCo Warp cannot vary per world")
    return out


def _kernels():
    """The controller kernels (built once, on first use: warp is imported lazily)."""
    global _K
    if "_K" in globals():
        return _K
    wp, _ = _import_warp()

    @wp.kernel
    def desired_acc(q_ref: wp.array3d(dtype=float), v_ref: wp.array3d(dtype=float), a_ref: wp.array3d(dtype=float),
                    k: int, qpos: wp.array2d(dtype=float), qvel: wp.array2d(dtype=float),
                    is_root: wp.array(dtype=int), kp: float, kd: float, a_des: wp.array2d(dtype=float)):
        # (nworld, nv): a_ref, plus root balance feedback (tracker step 2)
        w, i = wp.tid()
        a = a_ref[w, k, i]
        if is_root[i] != 0:
            a += kp * (q_ref[w, k, i] - qpos[w, i]) + kd * (v_ref[w, k, i] - qvel[w, i])
        a_des[w, i] = a

    @wp.kernel
    def actuate(q_ref: wp.array3d(dtype=float), v_ref: wp.array3d(dtype=float), k1: int,
                act_dof: wp.array(dtype=int), act_residual: wp.array(dtype=int), kv: wp.array2d(dtype=float),
                m_a: wp.array2d(dtype=float), bias: wp.array2d(dtype=float), lo: wp.array2d(dtype=float),
                hi: wp.array2d(dtype=float), ctrl: wp.array2d(dtype=float), qfrc_applied: wp.array2d(dtype=float)):
        # (nworld, nu): position targets + kv v_ref feed-forward, or the clipped residual root force
        w, u = wp.tid()
        dof = act_dof[u]
        if act_residual[u] == 0:
            ctrl[w, u] = q_ref[w, k1, dof]
            qfrc_applied[w, dof] = kv[w, u] * v_ref[w, k1, dof]
        else:
            ctrl[w, u] = wp.clamp(m_a[w, dof] + bias[w, dof], lo[w, u], hi[w, u])

    @wp.kernel
    def world_wrench(ctrl: wp.array2d(dtype=float), root_act: wp.array2d(dtype=int), rot_jnt: wp.array2d(dtype=int),
                     xaxis: wp.array2d(dtype=wp.vec3), acc: wp.array3d(dtype=float)):
        # (nworld, P): residual root force [N] and torque [N m] in the world (tracker._world_wrench)
        w, p = wp.tid()
        a0 = xaxis[w, rot_jnt[p, 0]]
        a1 = xaxis[w, rot_jnt[p, 1]]
        a2 = xaxis[w, rot_jnt[p, 2]]
        A = wp.mat33(a0[0], a0[1], a0[2], a1[0], a1[1], a1[2], a2[0], a2[1], a2[2])  # rows: hinge axes
        g = wp.vec3(ctrl[w, root_act[p, 3]], ctrl[w, root_act[p, 4]], ctrl[w, root_act[p, 5]])
        if wp.abs(wp.determinant(A)) > 1.0e-6:
            tq = wp.inverse(A) @ g
        else:  # the root tilt at 90 degrees: least-squares-like fallback
            tq = wp.transpose(A) @ g
        for j in range(3):
            acc[w, p, j] += ctrl[w, root_act[p, j]]
        acc[w, p, 3] += tq[0]
        acc[w, p, 4] += tq[1]
        acc[w, p, 5] += tq[2]

    _K = dataclasses.make_dataclass("K", ["desired_acc", "actuate", "world_wrench"])(
        desired_acc, actuate, world_wrench)
    return _K


def _spline(qpos: np.ndarray, fps: float):
    from scipy.interpolate import CubicSpline

    t = np.arange(len(qpos)) / fps
    if len(qpos) < 2:
        qpos, t = np.concatenate([qpos, qpos]), np.array([0.0, 1.0 / fps])
    return CubicSpline(t, qpos, axis=0, bc_type="natural" if len(qpos) > 2 else "not-a-knot")


@dataclasses.dataclass(eq=False)
class _Prepared:
    """One clip, retargeted, with its compiled scene and references (K control steps)."""

    persons: np.ndarray  # (P, N, J, 3) input joint positions [m]
    rets: list
    xml: str
    model: object
    layouts: list
    q_ref: np.ndarray  # (K, nv)
    v_ref: np.ndarray
    a_ref: np.ndarray
    k_ctrl: int
    nsub: int
    T: float


def _persons_of(clip, sample: int | None) -> list[np.ndarray]:
    persons = [clip.actor]
    if sample is not None:
        if clip.reactor_samples is None or not 0 <= sample < len(clip.reactor_samples):
            have = 0 if clip.reactor_samples is None else len(clip.reactor_samples)
            raise InputError(f"sample {sample} asked for, but the clip holds {have} reactor samples")
        persons.append(clip.reactor_samples[sample])
    elif clip.reactor is not None:
        persons.append(clip.reactor)
    return [np.asarray(p, dtype=np.float64) for p in persons]


def prepare(persons: Sequence[np.ndarray], skeleton, fps: float, cfg: TrackConfig) -> _Prepared:
    """Retargets one clip's persons and compiles its scene, exactly as ``track_arrays`` does."""
    N = persons[0].shape[0]
    if N < 2:
        raise InputError(f"a clip to track needs at least 2 frames, got {N}")
    geoms = [person_geometry(skeleton, p, config=cfg.humanoid) for p in persons]
    rets = [retarget(PersonKinematics(g, cfg.humanoid), p, config=cfg.retarget)
            for g, p in zip(geoms, persons, strict=True)]
    k_ctrl = max(1, round(cfg.control_hz / fps))
    T = 1.0 / (fps * k_ctrl)
    nsub = max(1, round(T / cfg.timestep))
    limits = None
    if cfg.residual:
        limits = [(cfg.residual_force_limit * total_mass(g, cfg.humanoid) * GRAVITY,
                   cfg.residual_torque_limit * total_mass(g, cfg.humanoid)) for g in geoms]
    humanoid = dataclasses.replace(cfg.humanoid, kp_scale=cfg.humanoid.kp_scale * cfg.kp_scale)
    xml, m = compile_scene(build_scene(geoms, SceneConfig(timestep=T / nsub, humanoid=humanoid),
                                       residual_limits=limits))
    if m.nq != m.nv:
        raise InputError(f"the mjwarp backend needs nq == nv scenes, got nq={m.nq}, nv={m.nv}")
    layouts = [person_layout(m, i, skeleton) for i in range(len(persons))]
    t_ctrl = np.arange((N - 1) * k_ctrl + 2) * T
    q, v, a = (np.zeros((len(t_ctrl), m.nv)) for _ in range(3))
    for lay, r in zip(layouts, rets, strict=True):
        s = _spline(r.qpos, fps)
        a0, a1 = lay.qpos_adr
        q[:, a0:a1], v[:, a0:a1], a[:, a0:a1] = s(t_ctrl), s.derivative(1)(t_ctrl), s.derivative(2)(t_ctrl)
    return _Prepared(np.stack(persons), rets, xml, m, layouts, q, v, a, k_ctrl, nsub, T)


def _contact_parts(m, layouts, skeleton) -> np.ndarray:
    """(ngeom,) part name of each geom (``actor:left_foot``, ``ground``; "" for none), as the C tracker."""
    import mujoco

    from remos_sim.capsules import body_capsules

    caps = body_capsules(skeleton)
    kind_of = dict(zip(caps.names, caps.part, strict=True))
    parts, kinds = {}, {}
    for lay in layouts:
        for g, name in zip(lay.geom_ids, lay.geom_part, strict=True):
            parts[int(g)] = lay.prefix[:-1] + ":" + name
            kinds[int(g)] = kind_of.get(name, "")
    parts[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ground")] = "ground"
    return ContactReader(m, parts, kinds).part


def _group_key(p: _Prepared) -> tuple:
    m = p.model
    return (m.nq, m.nu, m.ngeom, m.nbody, len(p.layouts), p.k_ctrl, p.nsub, round(p.T, 12))


def track_clips_mjwarp(clips: Sequence, config: TrackConfig | None = None, *,
                       backend: MjwarpConfig | None = None, samples: Sequence[int | None] | None = None,
                       ) -> list[TrackResult]:
    """Tracks many :class:`~remos_sim.motion.clip.PairClip` s as worlds of MuJoCo Warp batches.

    Args:
      clips: the clips (actor, and the reactor where present).
      config: tracker settings; ``inverse_dynamics`` and ``touch`` are ignored (the batch is plain PD + residual on
        plain retargeting).
      backend: device and buffer sizes.
      samples: per clip, a reactor sample index to track instead of ``reactor`` (None: the reactor).

    Returns:
      One TrackResult per clip, in order.
    """
    cfg = config or TrackConfig()
    backend = backend or MjwarpConfig()
    if samples is not None and len(samples) != len(clips):
        raise InputError(f"samples must give one entry per clip: {len(clips)} clips, {len(samples)} entries")
    preps = [prepare(_persons_of(c, None if samples is None else samples[i]), c.skeleton, c.fps, cfg)
             for i, c in enumerate(clips)]
    return track_prepared(preps, [c.skeleton for c in clips], [float(c.fps) for c in clips], cfg, backend)


def track_prepared(preps: Sequence[_Prepared], skeletons: Sequence, fps: Sequence[float], cfg: TrackConfig,
                   backend: MjwarpConfig) -> list[TrackResult]:
    """Runs prepared clips, grouped into batches of equal structure; results in input order."""
    groups: dict[tuple, list[int]] = {}
    for i, p in enumerate(preps):
        groups.setdefault(_group_key(p) + (skeletons[i].name,), []).append(i)
    out: list[TrackResult | None] = [None] * len(preps)
    for idx in groups.values():
        for s in range(0, len(idx), backend.max_worlds):
            chunk = idx[s : s + backend.max_worlds]
            res = _run_batch([preps[i] for i in chunk], skeletons[chunk[0]], [fps[i] for i in chunk], cfg, backend)
            for i, r in zip(chunk, res, strict=True):
                out[i] = r
    return out  # type: ignore[return-value]


def _run_batch(preps: Sequence[_Prepared], skeleton, fps: Sequence[float], cfg: TrackConfig,
               backend: MjwarpConfig) -> list[TrackResult]:
    import mujoco

    wp, mjw = _import_warp()
    K = _kernels()
    device = resolve_device(backend.device)
    W = len(preps)
    p0 = preps[0]
    m0 = p0.model
    nv, nu, P = m0.nv, m0.nu, len(p0.layouts)
    k_ctrl, nsub = p0.k_ctrl, p0.nsub
    Ns = np.array([p.persons.shape[1] for p in preps])
    Nmax = int(Ns.max())
    Kmax = (Nmax - 1) * k_ctrl + 2

    def padded(a: np.ndarray, hold: bool) -> np.ndarray:  # (K, nv) -> (Kmax, nv): hold q, zero v and a
        if len(a) == Kmax:
            return a
        tail = np.repeat(a[-1:], Kmax - len(a), 0) if hold else np.zeros((Kmax - len(a), nv))
        return np.concatenate([a, tail])

    q_ref = np.stack([padded(p.q_ref, True) for p in preps]).astype(np.float32)  # (W, Kmax, nv)
    v_ref = np.stack([padded(p.v_ref, False) for p in preps]).astype(np.float32)
    a_ref = np.stack([padded(p.a_ref, False) for p in preps]).astype(np.float32)

    lay0 = p0.layouts
    is_root = np.zeros(nv, np.int32)
    for lay in lay0:
        is_root[lay.root_dofs] = 1
    act_dof = np.asarray(m0.jnt_dofadr[m0.actuator_trnid[:, 0]], np.int32)
    act_res = np.zeros(nu, np.int32)
    for lay in lay0:
        act_res[lay.root_actuator_ids] = 1
    kv = np.stack([-p.model.actuator_biasprm[:, 2] for p in preps]).astype(np.float32)  # (W, nu)
    lo = np.stack([p.model.actuator_ctrlrange[:, 0] for p in preps]).astype(np.float32)
    hi = np.stack([p.model.actuator_ctrlrange[:, 1] for p in preps]).astype(np.float32)
    residual = all(len(lay.root_actuator_ids) == 6 for lay in lay0)
    root_act = np.array([lay.root_actuator_ids if residual else np.zeros(6, int) for lay in lay0], np.int32)
    rot_jnt = np.array([[mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_JOINT, f"{lay.prefix}root_{a}")
                         for a in ("yaw", "tilt_x", "tilt_y")] for lay in lay0], np.int32)
    parts = _contact_parts(m0, lay0, skeleton)
    body_ids = np.stack([lay.body_ids for lay in lay0])  # (P, J)
    adr = [lay.qpos_adr for lay in lay0]

    d0 = mujoco.MjData(m0)
    with wp.ScopedDevice(device):
        m = batch_model([p.model for p in preps], device=device)
        d = mjw.put_data(m0, d0, nworld=W, nconmax=backend.nconmax, njmax=backend.njmax)
        qpos0 = q_ref[:, 0].copy()
        d.qpos.assign(qpos0)
        d.qvel.assign(v_ref[:, 0].copy())
        mjw.forward(m, d)
        dq_ref, dv_ref, da_ref = (wp.zeros((W, k_ctrl + 1, nv), dtype=float) for _ in range(3))
        a_des = wp.zeros((W, nv), dtype=float)
        m_a = wp.zeros((W, nv), dtype=float)
        is_root_d, act_dof_d, act_res_d = wp.array(is_root), wp.array(act_dof), wp.array(act_res)
        kv_d, lo_d, hi_d = wp.array(kv), wp.array(lo), wp.array(hi)
        root_act_d, rot_jnt_d = wp.array(root_act), wp.array(rot_jnt)
        acc = wp.zeros((W, P, 3 * 2), dtype=float)
        naconmax = int(d.naconmax) if hasattr(d, "naconmax") else backend.nconmax * W

        J = skeleton.num_joints
        qpos_out = np.zeros((W, P, Nmax, adr[0][1] - adr[0][0]))
        sim_pos = np.zeros((W, P, Nmax, J, 3))
        wrench = np.zeros((W, P, Nmax, 6))
        records: list[list[ContactRecord]] = [[] for _ in range(W)]
        unstable = np.full(W, -1)
        last_good = qpos0.astype(np.float64)

        def read_contacts(n: int, active: np.ndarray) -> None:
            nacon = int(d.nacon.numpy()[0])
            if nacon >= naconmax:
                raise SimulationError(f"MuJoCo Warp contact buffer full ({nacon} contacts for {W} worlds); "
                                      f"raise MjwarpConfig.nconmax (now {backend.nconmax})")
            if nacon == 0:
                return
            geom = d.contact.geom.numpy()[:nacon]
            world = d.contact.worldid.numpy()[:nacon]
            pos = d.contact.pos.numpy()[:nacon].astype(np.float64)
            frame = d.contact.frame.numpy()[:nacon].astype(np.float64)
            dist = d.contact.dist.numpy()[:nacon].astype(np.float64)
            force = wp.zeros(nacon, dtype=wp.spatial_vector)
            mjw.contact_force(m, d, wp.array(np.arange(nacon, dtype=np.int32)), False, force)
            f_n = force.numpy()[:, 0].astype(np.float64)
            p1, p2 = parts[geom[:, 0]], parts[geom[:, 1]]
            keep = (p1 != "") & (p2 != "") & (p1 != p2)
            for w in np.flatnonzero(active):
                sel = np.flatnonzero(keep & (world == w))
                if len(sel) == 0:
                    continue
                sel = sel[np.lexsort((geom[sel, 1], geom[sel, 0]))]  # C order: by geom pair
                a, b, normals = [], [], []
                for i in sel:
                    pa, pb, nrm = p1[i], p2[i], frame[i, 0].copy()
                    if _ORDER[pa.split(":")[0]] > _ORDER[pb.split(":")[0]]:
                        pa, pb, nrm = pb, pa, -nrm
                    a.append(pa)
                    b.append(pb)
                    normals.append(nrm)
                k = len(sel)
                records[w].append(ContactRecord(np.full(k, n, np.int32), np.asarray(a, dtype=str),
                                                np.asarray(b, dtype=str), pos[sel], np.asarray(normals),
                                                -dist[sel], f_n[sel], f_n[sel], np.zeros(k, bool)))

        def record(n: int, active: np.ndarray) -> None:
            if backend.record_contacts:
                read_contacts(n, active)
            mjw.kinematics(m, d)  # joint positions of the current qpos (step leaves the previous ones)
            q = d.qpos.numpy().astype(np.float64)
            x = d.xpos.numpy().astype(np.float64)
            for w in np.flatnonzero(active):
                for i in range(P):
                    qpos_out[w, i, n] = q[w, adr[i][0]:adr[i][1]]
                    sim_pos[w, i, n] = x[w, body_ids[i]]
            last_good[active] = q[active]

        record(0, np.ones(W, bool))
        wall0 = time.perf_counter()
        k = 0
        for n in range(1, Nmax):
            for arr_d, arr in ((dq_ref, q_ref), (dv_ref, v_ref), (da_ref, a_ref)):
                arr_d.assign(np.ascontiguousarray(arr[:, k : k + k_ctrl + 1]))
            acc.zero_()
            for c in range(k_ctrl):
                wp.launch(K.desired_acc, dim=(W, nv), inputs=[dq_ref, dv_ref, da_ref, c, d.qpos, d.qvel, is_root_d,
                                                               float(cfg.root_kp), float(cfg.root_kd), a_des])
                mjw.mul_m(m, d, m_a, a_des)
                wp.launch(K.actuate, dim=(W, nu), inputs=[dq_ref, dv_ref, c + 1, act_dof_d, act_res_d, kv_d, m_a,
                                                           d.qfrc_bias, lo_d, hi_d, d.ctrl, d.qfrc_applied])
                if residual:
                    wp.launch(K.world_wrench, dim=(W, P), inputs=[d.ctrl, root_act_d, rot_jnt_d, d.xaxis, acc])
                for _ in range(nsub):
                    mjw.step(m, d)
                k += 1
            qpos = d.qpos.numpy()
            qvel = d.qvel.numpy()
            bad = ~(np.isfinite(qpos).all(1) & np.isfinite(qvel).all(1)) | (np.abs(np.nan_to_num(qvel, nan=np.inf))
                                                                            .max(1) > cfg.max_qvel)
            live = (unstable < 0) & (n < Ns)
            newly = bad & live
            if newly.any():  # freeze those worlds at their last stable state, the others go on
                unstable[newly] = n
                qpos[newly] = last_good[newly]
                qvel[newly] = 0.0
                d.qpos.assign(qpos)
                d.qvel.assign(qvel)
            active = live & ~newly
            wrench[:, :, n] = acc.numpy() / k_ctrl
            record(n, active)
        wp.synchronize()
        wall = time.perf_counter() - wall0

    results = []
    for w, p in enumerate(preps):
        N = int(Ns[w])
        u = int(unstable[w])
        sp, qo, wr = sim_pos[w, :, :N], qpos_out[w, :, :N], wrench[w, :, :N]
        if u >= 0:
            qo[:, u:] = qo[:, u - 1 : u]
            sp[:, u:] = sp[:, u - 1 : u]
            wr[:, u:] = 0.0
        err = np.linalg.norm(sp - p.persons, axis=-1).mean(axis=-1)
        fall = np.array([int(np.flatnonzero(e > cfg.fall_distance)[0]) if (e > cfg.fall_distance).any() else -1
                         for e in err])
        contacts = ContactRecord.concat(records[w]) if records[w] else empty_record()
        steps = (N - 1 if u < 0 else u - 1) * k_ctrl
        results.append(TrackResult(
            sim_positions=sp, qpos=qo, target_qpos=np.stack([r.qpos for r in p.rets]),
            target_positions=np.stack([r.positions for r in p.rets]), input_positions=p.persons,
            retarget_residual_mm=np.stack([r.residual_mm for r in p.rets]), residual_wrench=wr,
            contacts=contacts, unstable_frame=u, fall_frame=fall,
            mass=np.array([lay.mass for lay in p.layouts]), scene_xml=p.xml, fps=float(fps[w]),
            sim_seconds=float(max(steps, 0) * p.T), wall_seconds=float(wall), config=cfg,
        ))  # fmt: skip
    return results
