"""The tracked pair as a USD scene: native capsules, per-frame time samples, contacts and a camera.

Layout of the stage (Z up, metres, one time code per frame of the clip):

    /World                    default prim; variant set ``display`` = sim | sim_and_ghost | ghost
      Looks/                  UsdPreviewSurface materials (actor red, reactor blue, as in the paper)
      Ground                  a quad at z = 0 under the whole clip
      Camera                  framing both persons over the whole clip
      Actor/, Reactor/
        Sim/Body/<body>/...   the simulated humanoid: one Xform per MuJoCo body, nested like the
                              MJCF, with time-sampled translate + orient relative to its parent;
                              its geoms are static children (Capsule, Sphere, Cube, Cylinder, Mesh)
        Sim/Joints            the simulated joint positions as Points
        Ghost/Body/...        the kinematic target (``*_target_qpos``), translucent, where present
        Ghost/Joints          the sampled (kinematic) joint positions as Points
      Contacts/Person, Contacts/Ground          contact points per frame (Points)
      Contacts/PersonForce, Contacts/GroundForce arrows of the normal force on part1 (the actor where
                              involved, the person for ground contacts): along -normal, length = force * scale

A MuJoCo capsule (radius, half-length, along local z) is a ``UsdGeom.Capsule`` with axis Z, the same
radius and height = 2 * half-length: the map is exact, so reading the stage back gives MuJoCo's
geom poses. Each gprim's customData ``mujoco:geom`` names the MuJoCo geom it stands for.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from remos_sim.errors import InputError
from remos_sim.export.simdata import PERSONS, SimScene, body_poses
from remos_sim.fileio import atomic_path

SUFFIXES = (".usda", ".usdc", ".usd")
DISPLAY_VARIANTS = ("sim", "sim_and_ghost", "ghost")
# The paper's colours (Figs. 1-3): actor red, reactor blue.
COLORS = {"actor": (0.80, 0.12, 0.10), "reactor": (0.10, 0.30, 0.85), "ground": (0.55, 0.55, 0.52),
          "contact_person": (1.0, 0.85, 0.0), "contact_ground": (0.1, 0.8, 0.3)}


@dataclasses.dataclass(frozen=True, kw_only=True)
class UsdExportConfig:
    """How the scene is written.

    Attributes:
      display: the default selection of the ``display`` variant set: sim, sim_and_ghost or ghost.
      ghost_opacity: opacity of the kinematic target, in (0, 1].
      force_scale: arrow length per newton of normal force [m/N].
      joint_width: diameter of the joint points [m].
      contact_width: diameter of the contact points [m].
      ground_margin: how far the ground quad reaches past the persons' footprint [m].
      focal_length: camera focal length [mm] (35 mm film back, 16:9).
    """

    display: str = "sim_and_ghost"
    ghost_opacity: float = 0.3
    force_scale: float = 0.001
    joint_width: float = 0.03
    contact_width: float = 0.04
    ground_margin: float = 1.0
    focal_length: float = 35.0

    def __post_init__(self) -> None:
        if self.display not in DISPLAY_VARIANTS:
            raise InputError(f"display must be one of {DISPLAY_VARIANTS}, got {self.display!r}")
        if not 0 < self.ghost_opacity <= 1:
            raise InputError(f"ghost_opacity must be in (0, 1], got {self.ghost_opacity}")
        for k in ("force_scale", "joint_width", "contact_width", "focal_length"):
            if not getattr(self, k) > 0:
                raise InputError(f"{k} must be positive, got {getattr(self, k)}")
        if self.ground_margin < 0:
            raise InputError(f"ground_margin must be >= 0, got {self.ground_margin}")


# Quaternions (w, x, y, z), vectorized over leading axes -------------------------------------------

def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def _qconj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _qrot(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotates vectors (..., 3) by unit quaternions (..., 4)."""
    u, w = q[..., 1:], q[..., :1]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def local_poses(model: Any, xpos_w: np.ndarray, xquat_w: np.ndarray, parent: np.ndarray) -> tuple[
        np.ndarray, np.ndarray]:
    """Body poses relative to `parent` (nbody,) body ids; -1 means relative to the world.

    Args:
      xpos_w: (N, nbody, 3) world origins [m]; xquat_w: (N, nbody, 4) world orientations.

    Returns:
      (N, nbody, 3) local translations [m] and (N, nbody, 4) local orientations (w, x, y, z).
    """
    has = parent >= 0
    pp = np.where(has, parent, 0)
    ppos = np.where(has[None, :, None], xpos_w[:, pp], 0.0)
    pquat = np.where(has[None, :, None], xquat_w[:, pp], np.array([1.0, 0, 0, 0]))
    inv = _qconj(pquat)
    lpos = _qrot(inv, xpos_w - ppos)
    lquat = _qmul(inv, xquat_w)
    lquat *= np.where(lquat[..., :1] < 0, -1.0, 1.0)  # one hemisphere, so interpolation takes the short way
    return lpos, lquat


# Stage building ------------------------------------------------------------------------------------

def _identifier(name: str, taken: set[str]) -> str:
    from pxr import Tf

    base = Tf.MakeValidIdentifier(name) or "prim"
    out, k = base, 1
    while out in taken:
        out, k = f"{base}_{k}", k + 1
    taken.add(out)
    return out


def _short_name(name: str, person: str) -> str:
    return name[len(person) + 1:] if name.startswith(person) and len(name) > len(person) + 1 else name


def _set_color(gprim: Any, rgb: tuple[float, float, float], opacity: float | None = None) -> None:
    from pxr import Gf, UsdGeom

    gprim.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set([Gf.Vec3f(*rgb)])
    if opacity is not None:
        gprim.CreateDisplayOpacityPrimvar(UsdGeom.Tokens.constant).Set([float(opacity)])


def _material(stage: Any, path: str, rgb: tuple[float, float, float], opacity: float = 1.0) -> Any:
    from pxr import Gf, Sdf, UsdShade

    mat = UsdShade.Material.Define(stage, path)
    sh = UsdShade.Shader.Define(stage, f"{path}/PreviewSurface")
    sh.CreateIdAttr("UsdPreviewSurface")
    sh.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*rgb))
    sh.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.6)
    sh.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(float(opacity))
    mat.CreateSurfaceOutput().ConnectToSource(sh.ConnectableAPI(), "surface")
    return mat


def _bind(prim: Any, material: Any) -> None:
    from pxr import UsdShade

    UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)


def _xform_ops(prim: Any, pos: np.ndarray, quat: np.ndarray, *, scale: np.ndarray | None = None) -> None:
    """Authors translate, orient (and scale) ops; (N, 3)/(N, 4) arrays become time samples, (3,)/(4,) static.

    Double precision: float quaternions of small rotations lose ~1e-5 rad in w, which a 20-body chain
    turns into ~1e-4 m at the feet; doubles keep the read-back within 1e-12 m of MuJoCo.
    """
    from pxr import Gf, UsdGeom

    xf = UsdGeom.Xformable(prim)
    t_op = xf.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
    o_op = xf.AddOrientOp(UsdGeom.XformOp.PrecisionDouble)
    for op, val, make in ((t_op, pos, lambda v: Gf.Vec3d(*v)), (o_op, quat, lambda q: Gf.Quatd(*q))):
        if val.ndim == 1:
            op.Set(make(val.tolist()))
        else:
            attr = op.GetAttr()
            for i, v in enumerate(val.tolist()):
                attr.Set(make(v), float(i))
    if scale is not None:
        xf.AddScaleOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*scale.tolist()))


def _static_or_sampled(a: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """`a` (N, k) as one row where it never changes (within `tol`), else as is."""
    return a[0] if np.abs(a - a[0]).max(initial=0.0) <= tol else a


def _geom_prim(stage: Any, parent: str, model: Any, g: int, taken: set[str]) -> Any | None:
    """A static gprim under `parent` for MuJoCo geom `g` (its pose relative to its body), or None."""
    import mujoco
    from pxr import Gf, UsdGeom, Vt

    T = mujoco.mjtGeom
    gtype, size = int(model.geom_type[g]), model.geom_size[g]
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
    path = f"{parent}/{_identifier(name.rsplit('/', 1)[-1], taken)}"
    scale = None
    if gtype == T.mjGEOM_CAPSULE:
        gp = UsdGeom.Capsule.Define(stage, path)
        gp.CreateAxisAttr(UsdGeom.Tokens.z)
        gp.CreateRadiusAttr(float(size[0]))
        gp.CreateHeightAttr(float(2 * size[1]))
    elif gtype == T.mjGEOM_CYLINDER:
        gp = UsdGeom.Cylinder.Define(stage, path)
        gp.CreateAxisAttr(UsdGeom.Tokens.z)
        gp.CreateRadiusAttr(float(size[0]))
        gp.CreateHeightAttr(float(2 * size[1]))
    elif gtype == T.mjGEOM_SPHERE:
        gp = UsdGeom.Sphere.Define(stage, path)
        gp.CreateRadiusAttr(float(size[0]))
    elif gtype == T.mjGEOM_ELLIPSOID:
        gp = UsdGeom.Sphere.Define(stage, path)
        gp.CreateRadiusAttr(1.0)
        scale = np.asarray(size, np.float64)
    elif gtype == T.mjGEOM_BOX:
        gp = UsdGeom.Cube.Define(stage, path)
        gp.CreateSizeAttr(2.0)  # a cube from -1 to 1, scaled by the half-sizes
        scale = np.asarray(size, np.float64)
    elif gtype == T.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        v0, nv = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
        f0, nf = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
        verts = model.mesh_vert[v0:v0 + nv].astype(np.float32)
        gp = UsdGeom.Mesh.Define(stage, path)
        gp.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(verts))
        gp.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(nf, 3, np.int32)))
        gp.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(model.mesh_face[f0:f0 + nf].reshape(-1)))
        gp.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        gp.CreateExtentAttr([Gf.Vec3f(*verts.min(0).tolist()), Gf.Vec3f(*verts.max(0).tolist())])
    else:  # planes become the ground; height fields and SDFs are not exported
        return None
    _xform_ops(gp.GetPrim(), model.geom_pos[g], model.geom_quat[g], scale=scale)
    gp.GetPrim().SetCustomDataByKey("mujoco:geom", name)
    return gp


def _body_tree(stage: Any, root: str, model: Any, person: str, bodies: list[int], lpos: np.ndarray,
               lquat: np.ndarray, parent: np.ndarray, rgb: tuple[float, float, float],
               opacity: float | None) -> None:
    """One person's bodies as nested Xforms under `root` with their geoms."""
    import mujoco
    from pxr import UsdGeom

    UsdGeom.Xform.Define(stage, root)
    paths: dict[int, str] = {}
    taken: dict[str, set[str]] = {root: set()}
    for b in bodies:  # MuJoCo orders bodies parents first
        up = paths.get(int(parent[b]), root)
        bname = _short_name(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}", person)
        path = f"{up}/{_identifier(bname, taken.setdefault(up, set()))}"
        paths[b] = path
        taken[path] = set()
        prim = UsdGeom.Xform.Define(stage, path).GetPrim()
        _xform_ops(prim, _static_or_sampled(lpos[:, b]), _static_or_sampled(lquat[:, b]))
        for g in range(int(model.body_geomadr[b]), int(model.body_geomadr[b] + model.body_geomnum[b])):
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
                continue
            gp = _geom_prim(stage, path, model, g, taken[path])
            if gp is not None:
                _set_color(gp, rgb, opacity)


def _points(stage: Any, path: str, frames: list[np.ndarray], width: float, rgb: tuple[float, float, float],
            opacity: float | None = None) -> None:
    """A Points prim with one time sample per frame of (K_i, 3) positions [m] (K_i may vary)."""
    from pxr import Gf, UsdGeom, Vt

    pts = UsdGeom.Points.Define(stage, path)
    pts.CreateWidthsAttr([float(width)])
    pts.SetWidthsInterpolation(UsdGeom.Tokens.constant)
    p_attr, e_attr = pts.CreatePointsAttr(), pts.CreateExtentAttr()
    r = width / 2
    for i, p in enumerate(frames):
        p = np.asarray(p, np.float32).reshape(-1, 3)
        p_attr.Set(Vt.Vec3fArray.FromNumpy(p), float(i))
        if len(p):
            e_attr.Set([Gf.Vec3f(*(p.min(0) - r).tolist()), Gf.Vec3f(*(p.max(0) + r).tolist())], float(i))
        else:
            e_attr.Set([Gf.Vec3f(0, 0, 0), Gf.Vec3f(0, 0, 0)], float(i))
    _set_color(pts, rgb, opacity)


def _arrows(stage: Any, path: str, starts: list[np.ndarray], ends: list[np.ndarray], width: float,
            rgb: tuple[float, float, float]) -> None:
    """Linear BasisCurves, one 2-point curve per arrow, time-sampled per frame."""
    from pxr import Gf, UsdGeom, Vt

    cur = UsdGeom.BasisCurves.Define(stage, path)
    cur.CreateTypeAttr(UsdGeom.Tokens.linear)
    cur.CreateWidthsAttr([float(width)])
    cur.SetWidthsInterpolation(UsdGeom.Tokens.constant)
    p_attr, c_attr, e_attr = cur.CreatePointsAttr(), cur.CreateCurveVertexCountsAttr(), cur.CreateExtentAttr()
    r = width / 2
    for i, (a, b) in enumerate(zip(starts, ends, strict=True)):
        p = np.stack([a, b], axis=1).reshape(-1, 3).astype(np.float32)
        p_attr.Set(Vt.Vec3fArray.FromNumpy(p), float(i))
        c_attr.Set(Vt.IntArray.FromNumpy(np.full(len(a), 2, np.int32)), float(i))
        lo, hi = (p.min(0) - r, p.max(0) + r) if len(p) else (np.zeros(3), np.zeros(3))
        e_attr.Set([Gf.Vec3f(*lo.tolist()), Gf.Vec3f(*hi.tolist())], float(i))
    _set_color(cur, rgb)


def _camera(stage: Any, path: str, pts_w: np.ndarray, roots_w: np.ndarray, focal_length: float) -> None:
    """A camera that sees every point of `pts_w` (M, 3), looking across the line between the two persons."""
    from pxr import Gf, UsdGeom

    lo, hi = pts_w.min(0), pts_w.max(0)
    c, radius = (lo + hi) / 2, float(np.linalg.norm(hi - lo) / 2) + 0.1
    across = roots_w[1] - roots_w[0]
    across[2] = 0
    side = np.cross([0.0, 0.0, 1.0], across) if np.linalg.norm(across) > 1e-6 else np.array([0.0, -1.0, 0.0])
    side /= np.linalg.norm(side)
    view = side * np.cos(np.radians(20)) + np.array([0, 0, np.sin(np.radians(20))])
    h_ap, v_ap = 36.0, 20.25
    half_fov = np.arctan(min(h_ap, v_ap) / 2 / focal_length)
    dist = radius / np.sin(half_fov)
    eye = c + view * dist
    z = (eye - c) / np.linalg.norm(eye - c)  # the camera looks down its -z
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    cam = UsdGeom.Camera.Define(stage, path)
    cam.CreateFocalLengthAttr(float(focal_length))
    cam.CreateHorizontalApertureAttr(h_ap)
    cam.CreateVerticalApertureAttr(v_ap)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.05, float(dist + 4 * radius + 10)))
    m = Gf.Matrix4d(*x.tolist(), 0, *y.tolist(), 0, *z.tolist(), 0, *eye.tolist(), 1)
    UsdGeom.Xformable(cam).AddTransformOp().Set(m)


def _ground(stage: Any, path: str, pts_w: np.ndarray, margin: float) -> Any:
    from pxr import Gf, UsdGeom

    lo, hi = pts_w[:, :2].min(0) - margin, pts_w[:, :2].max(0) + margin
    mesh = UsdGeom.Mesh.Define(stage, path)
    quad = [Gf.Vec3f(float(lo[0]), float(lo[1]), 0), Gf.Vec3f(float(hi[0]), float(lo[1]), 0),
            Gf.Vec3f(float(hi[0]), float(hi[1]), 0), Gf.Vec3f(float(lo[0]), float(hi[1]), 0)]
    mesh.CreatePointsAttr(quad)
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    mesh.CreateNormalsAttr([Gf.Vec3f(0, 0, 1)])
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.constant)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateExtentAttr([quad[0], quad[2]])
    _set_color(mesh, COLORS["ground"])
    return mesh


def _usd_value(v: Any) -> Any:
    """A JSON-like value as something a USD dictionary holds (lists become JSON text)."""
    if isinstance(v, dict):
        return {str(k): _usd_value(x) for k, x in v.items()}
    if isinstance(v, bool | str):
        return v
    if isinstance(v, int | np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        return float(v)
    if v is None:
        return ""
    return json.dumps(v, default=str)


_DETAIL_KEYS = ("pairs", "config", "timing")  # per-pair tables and settings are not headline metrics


def headline_metrics(stats: dict, *, limit: int = 200) -> dict[str, float]:
    """Numeric scalars of a stats dict, flattened to ``a.b`` keys (the first `limit`; per-pair
    tables, ``config`` and ``timing`` left out)."""
    out: dict[str, float] = {}

    def walk(prefix: str, d: Any) -> None:
        if isinstance(d, dict):
            for k, v in d.items():
                if k in _DETAIL_KEYS:
                    continue
                walk(f"{prefix}.{k}" if prefix else str(k), v)
        elif isinstance(d, int | float) and not isinstance(d, bool) and len(out) < limit:
            out[prefix] = float(d)

    walk("", stats)
    return out


def scene_provenance(scene: SimScene) -> dict[str, Any]:
    """Checkpoint, seed, sampler, guidance and settings from the file's history, newest record first."""
    history = list(scene.clip.meta.get("history", []))
    out: dict[str, Any] = {}
    for rec in reversed(history):
        for k in ("checkpoint", "seed", "sampler", "steps", "guidance"):
            if k in rec and k not in out:
                out[k] = rec[k]
    out["settings"] = {str(r.get("verb", i)): {k: v for k, v in r.items() if k != "verb"}
                       for i, r in enumerate(history)}
    return out


def build_stage(scene: SimScene, *, config: UsdExportConfig = UsdExportConfig(),
                record: dict | None = None) -> Any:
    """The scene as an in-memory ``Usd.Stage`` (see the module docstring for its layout)."""
    from pxr import Usd, UsdGeom

    model, N = scene.model, scene.num_frames
    stage = Usd.Stage.CreateInMemory("scene.usda")
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(scene.fps)
    stage.SetFramesPerSecond(scene.fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(max(N - 1, 0))
    world = UsdGeom.Xform.Define(stage, "/World").GetPrim()
    stage.SetDefaultPrim(world)
    Usd.ModelAPI(world).SetKind("assembly")

    looks = {}
    UsdGeom.Scope.Define(stage, "/World/Looks")
    for p in PERSONS:
        looks[p] = _material(stage, f"/World/Looks/{p}", COLORS[p])
        looks[f"{p}_ghost"] = _material(stage, f"/World/Looks/{p}_ghost", COLORS[p], config.ghost_opacity)
    looks["ground"] = _material(stage, "/World/Looks/ground", COLORS["ground"])

    parent_all = model.body_parentid.copy()
    person = np.asarray(scene.body_person)
    # A body's USD parent is its MuJoCo parent where both belong to the same person, else the person root.
    parent = np.where(person[parent_all] == person, parent_all, -1)
    parent[0] = -1
    sim_pos, sim_quat = body_poses(model, scene.qpos)
    sim_l = local_poses(model, sim_pos, sim_quat, parent)
    tgt_l = None
    if scene.target_qpos is not None:
        tgt_pos, tgt_quat = body_poses(model, scene.target_qpos)
        tgt_l = local_poses(model, tgt_pos, tgt_quat, parent)

    roots = []
    for p in PERSONS:
        P = p.capitalize()
        bodies = [b for b in range(1, model.nbody) if scene.body_person[b] == p]
        roots.append(sim_pos[:, bodies[0]].mean(0))
        UsdGeom.Xform.Define(stage, f"/World/{P}")
        sim = UsdGeom.Xform.Define(stage, f"/World/{P}/Sim").GetPrim()
        _bind(sim, looks[p])
        _body_tree(stage, f"/World/{P}/Sim/Body", model, p, bodies, *sim_l, parent, COLORS[p], None)
        j_sim = scene.joints_sim(p)
        if j_sim is not None:
            _points(stage, f"/World/{P}/Sim/Joints", list(j_sim), config.joint_width, COLORS[p])
        ghost = UsdGeom.Xform.Define(stage, f"/World/{P}/Ghost").GetPrim()
        _bind(ghost, looks[f"{p}_ghost"])
        if tgt_l is not None:
            _body_tree(stage, f"/World/{P}/Ghost/Body", model, p, bodies, *tgt_l, parent, COLORS[p],
                       config.ghost_opacity)
        j_tgt = scene.joints_target(p)
        if j_tgt is not None:
            _points(stage, f"/World/{P}/Ghost/Joints", list(j_tgt), config.joint_width, COLORS[p],
                    config.ghost_opacity)

    # Props: geoms on the world body or on bodies of neither person (planes are the ground below).
    props = [b for b in range(model.nbody) if scene.body_person[b] == ""]
    prop_geoms = [g for b in props for g in range(int(model.body_geomadr[b]),
                                                  int(model.body_geomadr[b] + model.body_geomnum[b]))]
    if any(model.geom_type[g] != 0 for g in prop_geoms):  # 0: mjGEOM_PLANE
        _body_tree(stage, "/World/Props", model, "", [b for b in props if b > 0], *sim_l, parent,
                   COLORS["ground"], None)
        taken: set[str] = set()
        for g in range(int(model.body_geomadr[0]), int(model.body_geomadr[0] + model.body_geomnum[0])):
            if model.geom_type[g] != 0:
                gp = _geom_prim(stage, "/World/Props", model, g, taken)
                if gp is not None:
                    _set_color(gp, COLORS["ground"])

    # Contacts: points and force arrows per frame, inter-person and ground apart.
    c = scene.contacts
    off = c.frame_slices(N)
    is_ground = (c.part1 == "ground") | (c.part2 == "ground")
    UsdGeom.Xform.Define(stage, "/World/Contacts")
    for label, sel in (("Person", ~is_ground), ("Ground", is_ground)):
        key = f"contact_{label.lower()}"
        idx = [np.flatnonzero(sel[off[i]:off[i + 1]]) + off[i] for i in range(N)]
        _points(stage, f"/World/Contacts/{label}", [c.pos_w[k] for k in idx], config.contact_width, COLORS[key])
        _arrows(stage, f"/World/Contacts/{label}Force", [c.pos_w[k] for k in idx],
                [c.pos_w[k] - c.normal_w[k] * (c.force[k, None] * config.force_scale) for k in idx],
                config.contact_width / 4, COLORS[key])
    stage.GetPrimAtPath("/World/Contacts").SetCustomDataByKey("remos:force_scale_m_per_N", config.force_scale)

    everything = np.concatenate([sim_pos[:, 1:].reshape(-1, 3)] + (
        [scene.clip.actor.reshape(-1, 3)] + ([scene.clip.reactor.reshape(-1, 3)] if scene.clip.reactor
                                             is not None else [])))
    ground = _ground(stage, "/World/Ground", everything, config.ground_margin)
    _bind(ground.GetPrim(), looks["ground"])
    _camera(stage, "/World/Camera", everything, np.stack(roots), config.focal_length)

    vset = world.GetVariantSets().AddVariantSet("display")
    hide = {"sim": ("Ghost",), "sim_and_ghost": (), "ghost": ("Sim",)}
    for v in DISPLAY_VARIANTS:
        vset.AddVariant(v)
        vset.SetVariantSelection(v)
        with vset.GetVariantEditContext():
            for P in ("Actor", "Reactor"):
                for part in hide[v]:
                    UsdGeom.Imageable(stage.GetPrimAtPath(f"/World/{P}/{part}")).MakeInvisible()
    vset.SetVariantSelection(config.display)

    data = {
        "source": scene.path.name,
        "frames": N,
        "fps": float(scene.fps),
        "sim_unstable_frame": scene.unstable_frame,
        "force_scale_m_per_N": config.force_scale,
        "metrics": headline_metrics(scene.stats),
        **scene_provenance(scene),
    }
    if record:
        data["export"] = record
    layer = stage.GetRootLayer()
    layer.customLayerData = {"remos_sim": _usd_value(data)}
    layer.documentation = f"remos_sim tracked pair from {scene.path.name}: actor red, reactor blue"
    return stage


def export_usd(scene: SimScene, path: str | os.PathLike, *, config: UsdExportConfig = UsdExportConfig(),
               overwrite: bool = False, record: dict | None = None) -> Path:
    """Writes `scene` to `path` (.usda text, .usdc or .usd binary) atomically; returns the path.

    Raises:
      InputError: for an unknown suffix. OutputExistsError: where `path` exists and not `overwrite`.
    """
    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise InputError(f"{path}: a USD scene must end in one of {SUFFIXES}, got {path.suffix or 'no suffix'!r}")
    stage = build_stage(scene, config=config, record=record)
    with atomic_path(path, overwrite=overwrite) as tmp:
        if not stage.GetRootLayer().Export(str(tmp)):
            raise OSError(f"could not write {path}")
    return path


def validate_stage(stage: Any) -> list[str]:
    """Errors that OpenUSD's validators (``pxr.UsdValidation``, all registered) find on `stage`."""
    from pxr import UsdValidation

    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    return [f"{e.GetValidator().GetMetadata().name}: {e.GetMessage()}" for e in ctx.Validate(stage)
            if e.GetType() == UsdValidation.ValidationErrorType.Error]
