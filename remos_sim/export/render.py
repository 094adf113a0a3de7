"""A preview video and a contact sheet of a tracked pair, rendered offscreen by MuJoCo on the CPU.

MuJoCo renders through EGL (Debian's ``libegl1`` with Mesa's ``libgl1-mesa-dri``: llvmpipe, no GPU
needed). The actor is red, the reactor blue (the paper's colours); the kinematic target can follow as
a translucent ghost (``ghost=True``); each recorded contact is a yellow (person-person, MuJoCo's), white (a near
hand contact: within 1 cm, no force) or green (ground) sphere with an arrow along its normal, length = force * scale,
and the bodies in a person-person contact light up. The contact sheet has a title (which run, which sample),
a legend, and each tile counts person-person, near and ground contacts apart. The camera looks across the
line between the persons, so the gap between them shows. The MP4 is
encoded by the ffmpeg binary that the ``imageio-ffmpeg`` wheel ships.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import os
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from remos_sim.errors import InputError, RemosError
from remos_sim.export.simdata import SimScene, body_poses
from remos_sim.fileio import atomic_path, check_output

_RGBA = {"actor": (0.80, 0.12, 0.10, 1.0), "reactor": (0.10, 0.30, 0.85, 1.0)}
_CONTACT_RGBA = {"person": (1.0, 0.85, 0.0, 1.0), "near": (1.0, 1.0, 1.0, 1.0), "ground": (0.1, 0.85, 0.3, 1.0)}
_LEGEND = (("actor", _RGBA["actor"]), ("reactor", _RGBA["reactor"]),
           ("person-person contact (MuJoCo), body lit", _CONTACT_RGBA["person"]),
           ("near hand contact (< 1 cm, no force)", _CONTACT_RGBA["near"]), ("ground contact", _CONTACT_RGBA["ground"]))
_HIGHLIGHT = np.array([1.0, 0.85, 0.0])  # bodies in contact blend towards this


class RenderUnavailableError(RemosError):
    """No offscreen OpenGL (EGL) is available on this machine."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class RenderConfig:
    """How the preview is rendered.

    Attributes:
      width, height: video size [px] (even numbers; multiples of 8 keep ffmpeg from resizing).
      ghost: draw the kinematic target translucent where the file has ``*_target_qpos`` (about
        1.5x slower on a CPU: translucent geoms double the fill).
      force_scale: contact arrow length per newton [m/N].
      sheet_frames: key frames on the contact sheet; sheet_columns: frames per row.
      quality: ffmpeg quality, 0 (worst) to 10 (best).
      elevation: camera elevation [deg] (negative looks down).
      shadows: render shadows and reflections (about 3x slower on a CPU).
      antialias: 4x multisampling (about 3x slower on a CPU).
      mesh_detail: slices around a capsule (MuJoCo's ``numslices``; stacks are half of it).
    """

    width: int = 640
    height: int = 360
    ghost: bool = False
    force_scale: float = 0.001
    sheet_frames: int = 8
    sheet_columns: int = 4
    quality: float = 6.0
    elevation: float = -15.0
    shadows: bool = False
    antialias: bool = False
    mesh_detail: int = 16

    def __post_init__(self) -> None:
        for k in ("width", "height"):
            v = getattr(self, k)
            if not (16 <= v <= 4096 and v % 8 == 0):
                raise InputError(f"{k} must be a multiple of 8 in [16, 4096], got {v}")
        if self.sheet_frames < 1 or self.sheet_columns < 1:
            raise InputError(f"sheet_frames and sheet_columns must be >= 1, got {self.sheet_frames}, "
                             f"{self.sheet_columns}")
        if not self.force_scale > 0:
            raise InputError(f"force_scale must be positive, got {self.force_scale}")
        if not 4 <= self.mesh_detail <= 64:
            raise InputError(f"mesh_detail must be in [4, 64], got {self.mesh_detail}")
        if not 0 <= self.quality <= 10:
            raise InputError(f"quality must be in [0, 10], got {self.quality}")


@dataclasses.dataclass(frozen=True)
class RenderResult:
    """What `render_preview` wrote: paths, frame count, and render throughput [frames/s]."""

    video: Path | None
    sheet: Path | None
    frames: int
    seconds: float

    @property
    def frames_per_second(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else float("inf")


def egl_context(width: int, height: int) -> Any:
    """A current EGL OpenGL context of at least `width` x `height`.

    Raises:
      RenderUnavailableError: where EGL (libEGL with a Mesa or GPU driver) cannot be loaded.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    hint = ("render needs EGL for offscreen OpenGL: install Debian's libegl1 and libgl1-mesa-dri "
            "(apt-get install libegl1 libgl1-mesa-dri) and run with MUJOCO_GL=egl")
    if os.environ["PYOPENGL_PLATFORM"].lower() != "egl":
        raise RenderUnavailableError(f"{hint}; found PYOPENGL_PLATFORM={os.environ['PYOPENGL_PLATFORM']!r}")
    try:
        from mujoco.egl import GLContext

        ctx = GLContext(width, height)
        ctx.make_current()
    except Exception as e:  # a missing libEGL shows as ImportError, OSError or an EGL error
        raise RenderUnavailableError(f"{hint}; loading it failed: {type(e).__name__}: {e}") from None
    return ctx


def _geom_rgba(model: Any, scene: SimScene) -> np.ndarray:
    """(ngeom, 4) colours: each person's geoms in its colour, the rest as in the MJCF."""
    rgba = model.geom_rgba.copy()
    for g in range(model.ngeom):
        p = scene.body_person[model.geom_bodyid[g]]
        if p:
            rgba[g] = _RGBA[p]
    return rgba


def contact_kinds(scene: SimScene) -> np.ndarray:
    """(C,) ``person``, ``near`` or ``ground`` for each contact: near contacts are the file's ``contact_near``
    where it has one, else those of negative depth (older files)."""
    c = scene.contacts
    ground = (c.part1 == "ground") | (c.part2 == "ground")
    return np.where(ground, "ground", np.where(c.near, "near", "person"))


def _contact_bodies(model: Any, scene: SimScene) -> list[set[int]]:
    """For each frame, the ids of bodies in a person-person contact (``actor:<part>`` names resolved)."""
    import mujoco

    ids: dict[str, int] = {}
    for part in set(scene.contacts.part1.tolist()) | set(scene.contacts.part2.tolist()):
        person, _, name = part.partition(":")
        # A part is a capsule (geom ``actor/<capsule>``, as `track` writes) or a body (``actor/<body>``).
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{person}/{name}")
        b = int(model.geom_bodyid[g]) if g >= 0 else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY,
                                                                         f"{person}/{name}")
        if b > 0:
            ids[part] = b
    out: list[set[int]] = [set() for _ in range(scene.num_frames)]
    c = scene.contacts
    kinds = contact_kinds(scene)
    for f, a, b, k in zip(c.frame.tolist(), c.part1.tolist(), c.part2.tolist(), kinds.tolist(), strict=True):
        if 0 <= f < scene.num_frames and k == "person":
            out[f].update(ids[p] for p in (a, b) if p in ids)
    return out


def _camera_track(scene: SimScene, elevation: float) -> tuple[np.ndarray, float, float]:
    """Per-frame look-at points (N, 3) [m] (smoothed over 1 s), a fixed distance [m] and azimuth [deg]."""
    xpos, _ = body_poses(scene.model, scene.qpos)
    person = np.asarray(scene.body_person)
    centres = np.stack([xpos[:, person == p].mean(1) for p in ("actor", "reactor")], axis=1)  # (N, 2, 3)
    mid = centres.mean(1)
    k = max(1, int(round(scene.fps)))
    pad = np.pad(mid, ((k // 2, k - 1 - k // 2), (0, 0)), mode="edge")
    look = np.stack([np.convolve(pad[:, i], np.ones(k) / k, mode="valid") for i in range(3)], axis=1)
    pts = xpos[:, person != ""]
    spread = float(np.linalg.norm(pts - look[:, None], axis=-1).max())
    # The line between the persons: the main horizontal direction of actor -> reactor over the clip (an SVD,
    # so that persons who circle each other still give the direction they mostly hold). The camera looks
    # along its normal: both persons side by side in the image, the gap between them visible.
    d = (centres[:, 1] - centres[:, 0])[:, :2]
    d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-6)
    across = np.linalg.svd(d, full_matrices=False)[2][0] if len(d) else np.array([1.0, 0.0])
    if across @ d.sum(0) < 0:  # the SVD's sign is arbitrary: keep actor left, reactor right
        across = -across
    azimuth = float(np.degrees(np.arctan2(across[1], across[0]))) + 90.0
    return look, max(2.0, 2.6 * spread), azimuth


def _add_marker(scn: Any, gtype: int, rgba: tuple, *, pos=None, size=None, p0=None, p1=None, width=0.0) -> None:
    import mujoco

    if scn.ngeom >= scn.maxgeom:
        return
    g = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(g, gtype, np.zeros(3) if size is None else np.asarray(size, np.float64),
                        np.zeros(3) if pos is None else np.asarray(pos, np.float64), np.eye(3).ravel(),
                        np.asarray(rgba, np.float32))
    if p0 is not None:
        mujoco.mjv_connector(g, gtype, width, np.asarray(p0, np.float64), np.asarray(p1, np.float64))
    g.category = mujoco.mjtCatBit.mjCAT_DECOR
    scn.ngeom += 1


def render_frames(scene: SimScene, *, config: RenderConfig = RenderConfig(),
                  frames: Iterable[int] | None = None) -> Iterable[tuple[int, np.ndarray]]:
    """Yields (frame, (H, W, 3) uint8 image) for each of `frames` (default: all), rendered via EGL."""
    import mujoco

    model = scene.model
    W, H = config.width, config.height
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), W)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), H)
    model.vis.quality.offsamples = 4 if config.antialias else 0
    model.vis.quality.numslices = config.mesh_detail
    model.vis.quality.numstacks = max(4, config.mesh_detail // 2)
    model.vis.headlight.ambient[:] = 0.35
    model.vis.headlight.diffuse[:] = 0.65
    ctx = egl_context(W, H)
    con = None
    try:
        con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, con)
        c = scene.contacts
        off = c.frame_slices(scene.num_frames)
        max_c = int(np.diff(off).max(initial=0))
        scn = mujoco.MjvScene(model, maxgeom=2 * model.ngeom + 2 * max_c + 10)
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
            scn.flags[flag] = bool(config.shadows)
        scn.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        opt, pert = mujoco.MjvOption(), mujoco.MjvPerturb()
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        look, cam.distance, cam.azimuth = _camera_track(scene, config.elevation)
        cam.elevation = config.elevation
        d, d_ghost = mujoco.MjData(model), mujoco.MjData(model)
        rgba = _geom_rgba(model, scene)
        in_contact = _contact_bodies(model, scene)
        ghost = config.ghost and scene.target_qpos is not None
        kinds = contact_kinds(scene)
        rect = mujoco.MjrRect(0, 0, W, H)
        img = np.empty((H, W, 3), np.uint8)
        for i in range(scene.num_frames) if frames is None else frames:
            d.qpos[:] = scene.qpos[i]
            mujoco.mj_kinematics(model, d)
            cam.lookat[:] = look[i]
            mujoco.mjv_updateScene(model, d, opt, pert, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
            lit = in_contact[i]
            for k in range(scn.ngeom):
                g = scn.geoms[k]
                if g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                    col = rgba[g.objid].copy()
                    if model.geom_bodyid[g.objid] in lit:
                        col[:3] = 0.35 * col[:3] + 0.65 * _HIGHLIGHT
                    g.rgba[:] = col
            if ghost:
                n0 = scn.ngeom
                d_ghost.qpos[:] = scene.target_qpos[i]
                mujoco.mj_kinematics(model, d_ghost)
                mujoco.mjv_addGeoms(model, d_ghost, opt, pert, mujoco.mjtCatBit.mjCAT_DYNAMIC, scn)
                for k in range(n0, scn.ngeom):
                    g = scn.geoms[k]
                    if g.objtype == mujoco.mjtObj.mjOBJ_GEOM and scene.body_person[model.geom_bodyid[g.objid]]:
                        g.rgba[:] = (*rgba[g.objid][:3], 0.25)
                    else:
                        g.rgba[3] = 0.0
            for j in range(off[i], off[i + 1]):
                col = _CONTACT_RGBA[str(kinds[j])]
                _add_marker(scn, mujoco.mjtGeom.mjGEOM_SPHERE, col, pos=c.pos_w[j], size=(0.025, 0, 0))
                tip = c.pos_w[j] - c.normal_w[j] * (c.force[j] * config.force_scale)  # the force on part1
                if c.force[j] > 0:
                    _add_marker(scn, mujoco.mjtGeom.mjGEOM_ARROW, col, p0=c.pos_w[j], p1=tip, width=0.012)
            mujoco.mjr_render(rect, scn, con)
            k_i = kinds[off[i]:off[i + 1]]
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPLEFT, rect,
                               f"frame {i}  t {i / scene.fps:.2f} s\ncontacts: person {int((k_i == 'person').sum())}"
                               f"  near {int((k_i == 'near').sum())}  ground {int((k_i == 'ground').sum())}", "", con)
            mujoco.mjr_readPixels(img, None, rect, con)
            yield i, img[::-1].copy()
    finally:
        if con is not None:
            con.free()
        ctx.free()


def key_frames(num_frames: int, count: int) -> list[int]:
    """`count` frames spread evenly over the clip, first and last included."""
    return sorted(set(np.linspace(0, num_frames - 1, min(count, num_frames)).round().astype(int).tolist()))


def contact_sheet(images: list[np.ndarray], columns: int) -> np.ndarray:
    """Tiles (H, W, 3) images row by row into one image, a 4 px white gap between tiles."""
    H, W = images[0].shape[:2]
    rows = -(-len(images) // columns)
    gap = 4
    sheet = np.full((rows * H + (rows - 1) * gap, columns * W + (columns - 1) * gap, 3), 255, np.uint8)
    for k, im in enumerate(images):
        r, c = divmod(k, columns)
        sheet[r * (H + gap):r * (H + gap) + H, c * (W + gap):c * (W + gap) + W] = im
    return sheet


def sheet_figure(tiles: list[np.ndarray], columns: int, title: str) -> Any:
    """The contact sheet: the tiles (see :func:`contact_sheet`) under `title`, with the colour legend."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    img = contact_sheet(tiles, columns)
    H, W = img.shape[:2]
    dpi = 100
    fig = Figure(figsize=(W / dpi, H / dpi + 0.9), dpi=dpi)
    ax = fig.add_axes((0, 0, 1, H / (H + 0.9 * dpi)))
    ax.imshow(img, interpolation="nearest")
    ax.set_axis_off()
    fig.suptitle(title, x=0.01, y=0.985, ha="left", va="top", fontsize=14)
    fig.legend(handles=[Patch(facecolor=c[:3], edgecolor="black", label=n) for n, c in _LEGEND], loc="lower left",
               bbox_to_anchor=(0.005, H / (H + 0.9 * dpi)), ncol=len(_LEGEND), fontsize=11, frameon=False)
    return fig


def render_preview(scene: SimScene, video: str | os.PathLike | None, *, sheet: str | os.PathLike | None = None,
                   config: RenderConfig = RenderConfig(), overwrite: bool = False, title: str | None = None,
                   progress: Callable[[Iterable], Iterable] | None = None) -> RenderResult:
    """Renders `scene` to an MP4 at the clip's rate and/or a PNG contact sheet, both written atomically.

    `title` heads the contact sheet (default: the SIM file, sample 0: the sample its contacts are of).

    Raises:
      RenderUnavailableError: without EGL. OutputExistsError: an output exists and not `overwrite`.
    """
    import imageio_ffmpeg

    if video is None and sheet is None:
        raise InputError("nothing to render: give a video path, a sheet path or both")
    for p, sfx in ((video, ".mp4"), (sheet, ".png")):
        if p is not None:
            check_output(p, overwrite=overwrite)
            if Path(p).suffix.lower() != sfx:
                raise InputError(f"{p}: expected a {sfx} file, got {Path(p).suffix or 'no suffix'!r}")
    keys = key_frames(scene.num_frames, config.sheet_frames) if sheet is not None else []
    wanted = range(scene.num_frames) if video is not None else keys
    tiles: list[np.ndarray] = []
    t0 = time.perf_counter()
    n = 0
    it = iter(render_frames(scene, config=config, frames=wanted))
    first = next(it)  # opens EGL (or fails) before any output is started
    with atomic_path(video, overwrite=overwrite) if video is not None else contextlib.nullcontext() as tmp:
        writer = None
        if tmp is not None:
            writer = imageio_ffmpeg.write_frames(str(tmp), (config.width, config.height), fps=scene.fps,
                                                 quality=config.quality, macro_block_size=8,
                                                 ffmpeg_log_level="error")
            writer.send(None)
        try:
            frames = itertools.chain([first], it)
            for i, img in (progress(frames) if progress else frames):
                if writer is not None:
                    writer.send(img)
                if i in keys:
                    tiles.append(img)
                n += 1
        finally:
            if writer is not None:
                writer.close()
        seconds = time.perf_counter() - t0
        if sheet is not None:
            fig = sheet_figure(tiles, config.sheet_columns, title or f"{scene.path}: sample 0 (reactor), "
                                                                     f"{scene.num_frames} frames at {scene.fps:g} fps")
            with atomic_path(sheet, overwrite=overwrite) as tmp_sheet:
                fig.savefig(tmp_sheet, format="png")
    return RenderResult(Path(video) if video is not None else None, Path(sheet) if sheet is not None else None,
                        n, seconds)
