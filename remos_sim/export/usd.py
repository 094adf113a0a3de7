"""The tracked pair as a USD scene: native capsules, per-frame time samples, contacts and a camera.

Layout of the stage (Z up, metres, one time code per frame of the clip):

    /World                    default prim; variant set ``display`` = sim | sim_and_ghost | ghost
      Looks/                  UsdPreviewSurface materials (actor red, reactor blue, as in the paper),
                              bound on every gprim (Blender's importer reads a gprim's own binding only)
      Ground                  a quad at z = 0 under the whole clip
      Camera                  framing both persons over the whole clip
      Actor/, Reactor/
        Sim/Body/<body>/...   the simulated humanoid: one Xform per MuJoCo body, nested like the
                              MJCF, with time-sampled translate + orient relative to its parent;
                              its geoms are static children (Capsule, Sphere, Cube, Cylinder, Mesh)
        Sim/Joints            the simulated joint positions as Points
        Sim/Skel              a SkelRoot: Skeleton (the clip's joints, rest = the humanoid's T-pose)
                              and Animation (the simulated joint rotations and translations per
                              frame); Blender imports it as an armature, retargeting tools as a rig
        Ghost/Body/...        the kinematic target (``*_target_qpos``), translucent, where present
        Ghost/Joints          the sampled (kinematic) joint positions as Points
      Contacts/Touch, Contacts/Ground            MuJoCo contact points per frame (Points), between the
                              persons and with the ground
      Contacts/TouchForce, Contacts/GroundForce  arrows of the normal force on part1 (the actor where
                              involved, the person for ground contacts): along -normal, length = force * scale
      Contacts/Near           near contacts (within reach, no overlap, no force; SIM.npz
                              ``contact_near``, else depth < 0), in a colour of their own

A MuJoCo capsule (radius, half-length, along local z) is a ``UsdGeom.Capsule`` with axis Z, the same
radius and height = 2 * half-length: the map is exact, so reading the stage back gives MuJoCo's
geom poses. Each gprim's customData ``mujoco:geom`` names the MuJoCo geom it stands for.

Rotations and the camera's look-at are ``pxr.Gf``'s (``Gf.Quatd``, ``Gf.Matrix4d.SetLookAt``). The
layer's custom data records no absolute path of the machine that wrote it: a path inside the
repository is written relative to it (``models/remos-synth``), any other by its file name.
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
from remos_sim.resources import portable_paths

SUFFIXES = (".usda", ".usdc", ".usd")
DISPLAY_VARIANTS = ("sim", "sim_and_ghost", "ghost")
# How the geoms are written: triangle meshes (what Blender's importer gives materials to: it turns
# implicit shapes into meshes without their material binding) or native UsdGeom shapes (exact).
SHAPE_VARIANTS = ("mesh", "native")
_MESH_RADIAL = 12  # segments around a capsule, sphere or cylinder
_MESH_CAP_RINGS = 3  # rings from a pole to the equator
# The paper's colours (Figs. 1-3): actor red, reactor blue.
COLORS = {"actor": (0.80, 0.12, 0.10), "reactor": (0.10, 0.30, 0.85), "ground": (0.55, 0.55, 0.52),
          "contact_touch": (1.0, 0.85, 0.0), "contact_ground": (0.1, 0.8, 0.3), "contact_near": (0.65, 0.25, 0.95)}


@dataclasses.dataclass(frozen=True, kw_only=True)
class UsdExportConfig:
    """How the scene is written.

    Attributes:
      display: the default selection of the ``display`` variant set: sim, sim_and_ghost or ghost.
      shapes: the default selection of the ``shapes`` variant set: ``mesh`` (tessellated geoms, which
        Blender imports with their materials) or ``native`` (UsdGeom Capsule, Sphere, Cube, Cylinder).
      ghost_opacity: opacity of the kinematic target, in (0, 1].
      force_scale: arrow length per newton of normal force [m/N].
      joint_width: diameter of the joint points [m].
      contact_width: diameter of the contact points [m].
      ground_margin: how far the ground quad reaches past the persons' footprint [m].
      focal_length: camera focal length [mm] (35 mm film back, 16:9).
    """

    display: str = "sim_and_ghost"
    shapes: str = "mesh"
    ghost_opacity: float = 0.3
    force_scale: float = 0.001
    joint_width: float = 0.03
    contact_width: float = 0.04
    ground_margin: float = 1.0
    focal_length: float = 35.0

    def __post_init__(self) -> None:
        if self.display not in DISPLAY_VARIANTS:
            raise InputError(f"display must be one of {DISPLAY_VARIANTS}, got {self.display!r}")
        if self.shapes not in SHAPE_VARIANTS:
            raise InputError(f"shapes must be one of {SHAPE_VARIANTS}, got {self.shapes!r}")
        if not 0 < self.ghost_opacity <= 1:
            raise InputError(f"ghost_opacity must be in (0, 1], got {self.ghost_opacity}")
        for k in ("force_scale", "joint_width", "contact_width", "focal_length"):
            if not getattr(self, k) > 0:
                raise InputError(f"{k} must be positive, got {getattr(self, k)}")
        if self.ground_margin < 0:
            raise InputError(f"ground_margin must be >= 0, got {self.ground_margin}")


def local_poses(model: Any, xpos_w: np.ndarray, xquat_w: np.ndarray, parent: np.ndarray) -> tuple[
        np.ndarray, np.ndarray]:
    """Body poses relative to `parent` (nbody,) body ids; -1 means relative to the world.

    Args:
      xpos_w: (N, nbody, 3) world origins [m]; xquat_w: (N, nbody, 4) world orientations (w, x, y, z).

    Returns:
      (N, nbody, 3) local translations [m] and (N, nbody, 4) local orientations (w, x, y, z), by
      ``Gf.Quatd``: ``q_local = q_parent^-1 q``, ``p_local = q_parent^-1 (p - p_parent)``.
    """
    from pxr import Gf

    del model  # the poses say everything; kept for callers that pass the model
    N, B = xpos_w.shape[:2]
    parent = [int(p) for p in parent]
    pos_rows, quat_rows = [], []
    for n in range(N):
        q_w = [Gf.Quatd(*q) for q in xquat_w[n].tolist()]
        p_w = [Gf.Vec3d(*p) for p in xpos_w[n].tolist()]
        inv = [q.GetInverse() for q in q_w]
        for b, pb in enumerate(parent):
            q, p = q_w[b], p_w[b]
            if pb >= 0:
                p, q = inv[pb].Transform(p - p_w[pb]), inv[pb] * q
            if q.GetReal() < 0:  # one hemisphere, so interpolation takes the short way
                q = -q
            pos_rows.append(p)
            quat_rows.append((q.GetReal(), *q.GetImaginary()))
    lpos = np.asarray(pos_rows, dtype=np.float64).reshape(N, B, 3)
    lquat = np.asarray(quat_rows, dtype=np.float64).reshape(N, B, 4)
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


def _revolved(profile: list[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A closed surface of revolution about z from a (rho, z) profile, top to bottom, whose first and
    last points are poles (rho = 0): (P, 3) points, (F,) face vertex counts, (sum,) indices, faces
    counter-clockwise seen from outside (USD's right-handed orientation)."""
    M = _MESH_RADIAL
    th = 2 * np.pi * np.arange(M) / M
    pts, levels = [], []
    for rho, z in profile:
        if rho <= 0:
            levels.append([len(pts)])
            pts.append((0.0, 0.0, z))
        else:
            levels.append(list(range(len(pts), len(pts) + M)))
            pts.extend(zip(rho * np.cos(th), rho * np.sin(th), np.full(M, z), strict=True))
    counts, idx = [], []
    for up, lo in zip(levels[:-1], levels[1:], strict=True):
        for m in range(M):
            n = (m + 1) % M
            if len(up) == 1:
                counts.append(3), idx.extend((up[0], lo[m], lo[n]))
            elif len(lo) == 1:
                counts.append(3), idx.extend((up[m], lo[0], up[n]))
            else:
                counts.append(4), idx.extend((up[m], lo[m], lo[n], up[n]))
    return np.asarray(pts, np.float32), np.asarray(counts, np.int32), np.asarray(idx, np.int32)


def _cap_profile(radius: float, half: float) -> list[tuple[float, float]]:
    """(rho, z) of a capsule (a sphere where `half` is 0): two hemispheres `half` above and below."""
    K = _MESH_CAP_RINGS
    top = [(radius * np.sin(a), half + radius * np.cos(a)) for a in np.linspace(0, np.pi / 2, K + 1)]
    bottom = [(rho, -z) for rho, z in reversed(top)]
    return top + (bottom[1:] if half <= 0 else bottom)


_CUBE_FACES = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3))


def shape_mesh(gtype: int, size: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """MuJoCo geom `gtype` of `size` as a mesh in the geom's frame [m]: (P, 3) points, face counts and
    indices; None for types without one here (planes, meshes, height fields)."""
    import mujoco

    T = mujoco.mjtGeom
    r = float(size[0])
    if gtype == T.mjGEOM_CAPSULE:
        return _revolved(_cap_profile(r, float(size[1])))
    if gtype == T.mjGEOM_SPHERE:
        return _revolved(_cap_profile(r, 0.0))
    if gtype == T.mjGEOM_ELLIPSOID:
        pts, c, i = _revolved(_cap_profile(1.0, 0.0))
        return (pts * np.asarray(size, np.float32)).astype(np.float32), c, i
    if gtype == T.mjGEOM_CYLINDER:
        h = float(size[1])
        return _revolved([(0.0, h), (r, h), (r, -h), (0.0, -h)])
    if gtype == T.mjGEOM_BOX:
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float32)
        return ((corners * np.asarray(size, np.float32)).astype(np.float32), np.full(6, 4, np.int32),
                np.asarray(_CUBE_FACES, np.int32).reshape(-1))
    return None


def _mesh(stage: Any, path: str, points: np.ndarray, counts: np.ndarray, indices: np.ndarray) -> Any:
    from pxr import Gf, UsdGeom, Vt

    gp = UsdGeom.Mesh.Define(stage, path)
    gp.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
    gp.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(counts))
    gp.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(indices))
    gp.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    gp.CreateExtentAttr([Gf.Vec3f(*points.min(0).tolist()), Gf.Vec3f(*points.max(0).tolist())])
    return gp


def _geom_path(parent: str, model: Any, g: int, taken: set[str]) -> str:
    """The prim path of MuJoCo geom `g` under `parent` (a name not in `taken`, then taken)."""
    import mujoco

    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
    return f"{parent}/{_identifier(name.rsplit('/', 1)[-1], taken)}"


def _geom_prim(stage: Any, path: str, model: Any, g: int, *, mesh: bool = False) -> Any | None:
    """A static gprim at `path` for MuJoCo geom `g` (its pose relative to its body), or None.

    `mesh`: the geom as a triangle/quad mesh (:func:`shape_mesh`) instead of a native shape.
    """
    import mujoco
    from pxr import UsdGeom

    T = mujoco.mjtGeom
    gtype, size = int(model.geom_type[g]), model.geom_size[g]
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
    scale = None
    tess = shape_mesh(gtype, size) if mesh else None
    if tess is not None:
        gp = _mesh(stage, path, *tess)
    elif gtype == T.mjGEOM_CAPSULE:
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
        gp = _mesh(stage, path, verts, np.full(nf, 3, np.int32),
                   model.mesh_face[f0:f0 + nf].reshape(-1).astype(np.int32))
    else:  # planes become the ground; height fields and SDFs are not exported
        return None
    _xform_ops(gp.GetPrim(), model.geom_pos[g], model.geom_quat[g], scale=scale)
    gp.GetPrim().SetCustomDataByKey("mujoco:geom", name)
    return gp


def _body_tree(stage: Any, root: str, model: Any, person: str, bodies: list[int], lpos: np.ndarray,
               lquat: np.ndarray, parent: np.ndarray, rgb: tuple[float, float, float],
               opacity: float | None, material: Any) -> list[tuple]:
    """One person's bodies as nested Xforms under `root`; returns their geoms as gprim jobs
    ``(prim path, geom id, colour, opacity, material)`` for :func:`_shape_variants`."""
    import mujoco
    from pxr import UsdGeom

    UsdGeom.Xform.Define(stage, root)
    paths: dict[int, str] = {}
    taken: dict[str, set[str]] = {root: set()}
    jobs = []
    for b in bodies:  # MuJoCo orders bodies parents first
        up = paths.get(int(parent[b]), root)
        bname = _short_name(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}", person)
        path = f"{up}/{_identifier(bname, taken.setdefault(up, set()))}"
        paths[b] = path
        taken[path] = set()
        prim = UsdGeom.Xform.Define(stage, path).GetPrim()
        _xform_ops(prim, _static_or_sampled(lpos[:, b]), _static_or_sampled(lquat[:, b]))
        for g in range(int(model.body_geomadr[b]), int(model.body_geomadr[b] + model.body_geomnum[b])):
            if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE:
                jobs.append((_geom_path(path, model, g, taken[path]), g, rgb, opacity, material))
    return jobs


def _shape_variants(stage: Any, world: Any, model: Any, jobs: list[tuple], selection: str) -> None:
    """The gprims of `jobs` twice, in the ``shapes`` variants of `world`: meshes and native shapes."""
    vset = world.GetVariantSets().AddVariantSet("shapes")
    for v in SHAPE_VARIANTS:
        vset.AddVariant(v)
        vset.SetVariantSelection(v)
        with vset.GetVariantEditContext():
            for path, g, rgb, opacity, material in jobs:
                gp = _geom_prim(stage, path, model, g, mesh=v == "mesh")
                if gp is not None:
                    _set_color(gp, rgb, opacity)
                    _bind(gp.GetPrim(), material)
    vset.SetVariantSelection(selection)


def _points(stage: Any, path: str, frames: list[np.ndarray], width: float, rgb: tuple[float, float, float],
            opacity: float | None = None, material: Any = None) -> None:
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
    if material is not None:
        _bind(pts.GetPrim(), material)


def _arrows(stage: Any, path: str, starts: list[np.ndarray], ends: list[np.ndarray], width: float,
            rgb: tuple[float, float, float], material: Any) -> None:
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
    _bind(cur.GetPrim(), material)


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
    cam = UsdGeom.Camera.Define(stage, path)
    cam.CreateFocalLengthAttr(float(focal_length))
    cam.CreateHorizontalApertureAttr(h_ap)
    cam.CreateVerticalApertureAttr(v_ap)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.05, float(dist + 4 * radius + 10)))
    # SetLookAt gives the world-to-camera (view) matrix: the camera's transform is its inverse
    look = Gf.Matrix4d().SetLookAt(Gf.Vec3d(*eye.tolist()), Gf.Vec3d(*c.tolist()), Gf.Vec3d(0, 0, 1))
    UsdGeom.Xformable(cam).AddTransformOp().Set(look.GetInverse())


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


def _joint_bodies(model: Any, person: str, skeleton: Any) -> np.ndarray | None:
    """(J,) body id of each skeleton joint of `person` (``<person>/<joint>``), or None where a joint has none."""
    import mujoco

    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{person}/{n}") for n in skeleton.joint_names]
    return None if min(ids) < 0 else np.asarray(ids, dtype=np.int64)


def _skel(stage: Any, path: str, skeleton: Any, rest_pos: np.ndarray, rest_quat: np.ndarray, pos_w: np.ndarray,
          quat_w: np.ndarray) -> None:
    """A SkelRoot at `path` with a Skeleton of the clip's joints and its Animation.

    Args:
      rest_pos, rest_quat: (J, 3) rest offset [m] and (J, 4) rest orientation (w, x, y, z) of each
        joint's body in its parent's frame (``model.body_pos``, ``model.body_quat``): the rest pose.
      pos_w, quat_w: (N, J, 3) world positions [m] and (N, J, 4) orientations (w, x, y, z) of the
        joints' bodies per frame: the animation's local transforms follow from them.
    """
    from pxr import Gf, Tf, UsdSkel, Vt

    parents = np.asarray(skeleton.parents)
    tokens: list[str] = []
    for j, p in enumerate(parents):
        name = Tf.MakeValidIdentifier(skeleton.joint_names[j])
        tokens.append(name if p < 0 else f"{tokens[p]}/{name}")
    rest = [Gf.Matrix4d().SetTransform(Gf.Rotation(Gf.Quatd(*map(float, q))), Gf.Vec3d(*map(float, t)))
            for t, q in zip(rest_pos, rest_quat, strict=True)]
    bind: list[Any] = []
    for j, p in enumerate(parents):  # row vectors: world = local * parent's world
        bind.append(rest[j] * bind[p] if p >= 0 else rest[j])
    root = UsdSkel.Root.Define(stage, path)
    skel = UsdSkel.Skeleton.Define(stage, f"{path}/Skeleton")
    anim = UsdSkel.Animation.Define(stage, f"{path}/Animation")
    skel.CreateJointsAttr(tokens)
    skel.CreateJointNamesAttr(list(skeleton.joint_names))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray(rest))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray(bind))
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    anim.CreateJointsAttr(tokens)
    lpos, lquat = local_poses(None, pos_w, quat_w, parents)
    t_attr, r_attr = anim.CreateTranslationsAttr(), anim.CreateRotationsAttr()
    anim.CreateScalesAttr().Set(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * len(tokens)))
    for i in range(len(lpos)):
        t_attr.Set(Vt.Vec3fArray.FromNumpy(lpos[i].astype(np.float32)), float(i))
        # a GfQuatf is laid out imaginary first: (x, y, z, w)
        r_attr.Set(Vt.QuatfArray.FromNumpy(np.ascontiguousarray(lquat[i][:, [1, 2, 3, 0]], np.float32)), float(i))
    lo, hi = pos_w.reshape(-1, 3).min(0), pos_w.reshape(-1, 3).max(0)
    root.CreateExtentAttr([Gf.Vec3f(*lo.tolist()), Gf.Vec3f(*hi.tolist())])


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
    for k in ("ground", "contact_touch", "contact_near", "contact_ground"):
        looks[k] = _material(stage, f"/World/Looks/{k}", COLORS[k])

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

    roots, jobs = [], []
    for p in PERSONS:
        P = p.capitalize()
        bodies = [b for b in range(1, model.nbody) if scene.body_person[b] == p]
        roots.append(sim_pos[:, bodies[0]].mean(0))
        UsdGeom.Xform.Define(stage, f"/World/{P}")
        UsdGeom.Xform.Define(stage, f"/World/{P}/Sim")
        jobs += _body_tree(stage, f"/World/{P}/Sim/Body", model, p, bodies, *sim_l, parent, COLORS[p], None,
                           looks[p])
        j_sim = scene.joints_sim(p)
        if j_sim is not None:
            _points(stage, f"/World/{P}/Sim/Joints", list(j_sim), config.joint_width, COLORS[p],
                    material=looks[p])
        joint_bodies = _joint_bodies(model, p, scene.clip.skeleton)
        if joint_bodies is not None:
            _skel(stage, f"/World/{P}/Sim/Skel", scene.clip.skeleton, model.body_pos[joint_bodies],
                  model.body_quat[joint_bodies], sim_pos[:, joint_bodies], sim_quat[:, joint_bodies])
        UsdGeom.Xform.Define(stage, f"/World/{P}/Ghost")
        if tgt_l is not None:
            jobs += _body_tree(stage, f"/World/{P}/Ghost/Body", model, p, bodies, *tgt_l, parent, COLORS[p],
                               config.ghost_opacity, looks[f"{p}_ghost"])
        j_tgt = scene.joints_target(p)
        if j_tgt is not None:
            _points(stage, f"/World/{P}/Ghost/Joints", list(j_tgt), config.joint_width, COLORS[p],
                    config.ghost_opacity, looks[f"{p}_ghost"])

    # Props: geoms on the world body or on bodies of neither person (planes are the ground below).
    props = [b for b in range(model.nbody) if scene.body_person[b] == ""]
    prop_geoms = [g for b in props for g in range(int(model.body_geomadr[b]),
                                                  int(model.body_geomadr[b] + model.body_geomnum[b]))]
    if any(model.geom_type[g] != 0 for g in prop_geoms):  # 0: mjGEOM_PLANE
        jobs += _body_tree(stage, "/World/Props", model, "", [b for b in props if b > 0], *sim_l, parent,
                           COLORS["ground"], None, looks["ground"])
        taken: set[str] = set()
        jobs += [(_geom_path("/World/Props", model, g, taken), g, COLORS["ground"], None, looks["ground"])
                 for g in range(int(model.body_geomadr[0]), int(model.body_geomadr[0] + model.body_geomnum[0]))
                 if model.geom_type[g] != 0]
    _shape_variants(stage, world, model, jobs, config.shapes)

    # Contacts: points and force arrows per frame; touching between the persons, touching the ground,
    # and near contacts (no force: points only).
    c = scene.contacts
    off = c.frame_slices(N)
    is_ground = (c.part1 == "ground") | (c.part2 == "ground")
    UsdGeom.Xform.Define(stage, "/World/Contacts")
    for label, sel in (("Touch", ~is_ground & ~c.near), ("Ground", is_ground & ~c.near), ("Near", c.near)):
        key = f"contact_{label.lower()}"
        idx = [np.flatnonzero(sel[off[i]:off[i + 1]]) + off[i] for i in range(N)]
        _points(stage, f"/World/Contacts/{label}", [c.pos_w[k] for k in idx], config.contact_width, COLORS[key],
                material=looks[key])
        if label != "Near":
            _arrows(stage, f"/World/Contacts/{label}Force", [c.pos_w[k] for k in idx],
                    [c.pos_w[k] - c.normal_w[k] * (c.force[k, None] * config.force_scale) for k in idx],
                    config.contact_width / 4, COLORS[key], looks[key])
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
    layer.customLayerData = {"remos_sim": _usd_value(portable_paths(data))}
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
