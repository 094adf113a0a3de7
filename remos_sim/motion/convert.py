"""BVH files to a pair clip: units, Z up, floor, T-pose frame, resampling and the joint mapping.

The steps, in order (``remos-sim convert`` runs them through :func:`convert_bvh`):
  1. Read the actor's and (optionally) the reactor's BVH. Both must have the same joints (names and
     parents; bone lengths may differ) and be synchronized: same frame count and frame time.
  2. Drop leading frames (``skip_frames``). ``"auto"`` drops frame 0 where it is a conversion
     T-pose (see :func:`is_tpose_frame`), as in the CMU BVH conversion; the same number of frames is
     dropped from both files so they stay synchronized.
  3. Resample each joint's local rotation by slerp and its local translation linearly to ``fps``
     (rotations are interpolated before forward kinematics, frames are never just dropped).
  4. Forward kinematics in file units; scale to metres (``units``, ``"auto"`` from a plausible
     standing height), rotate Y up to Z up (``(x, y, z) -> (x, -z, y)``, right-handed).
  5. Map the joints: a CMU file (joints of ``cmu31``) onto ``smplh22``, the 22 body joints of
     ``smplh52`` (``skeleton="smplh52"``), or keep the file's own joints (``skeleton="source"``).
  6. Shift vertically so the lowest ankle or toe joint over the clip is at z = 0; a foot without a toe
     joint has its sole, not its ankle, on the floor: its lowest ankle is put at ``ANKLE_HEIGHT`` (the
     height above the sole that the humanoid builder gives such an ankle). ``floor="each"``
     (the default) shifts each person separately, so both persons' feet touch z = 0: joint centres sit
     at subject-dependent heights above the real floor (in the CMU pair the lowest toe joints are
     4.5 cm and 2.0 cm above it), so one shared offset would leave one person floating for good.
     ``"shared"`` uses one offset for both (the lower person's feet touch z = 0, the file's relative
     height is kept); ``"none"`` keeps the file's heights. Horizontal positions are kept as in the file.

A generic skeleton (``skeleton="source"`` on a non-CMU file) records the file's rest pose, its OFFSETs
in metres and Z up, as the skeleton's ``rest_offsets`` (the motion file's ``rest_offsets`` key), so the
humanoid is built on the file's rest pose rather than on its first frame.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from remos_sim.errors import InputError, SkeletonError
from remos_sim.motion.bvh import (
    ROTATION_CHANNELS,
    BvhMotion,
    bvh_positions,
    forward_kinematics,
    local_rotations,
    local_translations,
    read_bvh,
    resample_local,
)
from remos_sim.motion.clip import PairClip
from remos_sim.motion.units import (
    UNIT_CHOICES,
    UP_AXES,
    check_height,
    guess_units,
    unit_scale,
    up_to_z,
    vertical_extent,
)
from remos_sim.skeleton import ANKLE_HEIGHT, CMU31, CMU31_TO_SMPLH22, SMPLH22, Skeleton, joint_map

SKELETON_CHOICES = ("smplh52", "smplh22", "cmu31", "source")
FLOOR_CHOICES = ("each", "shared", "none")
# A frame-0 T-pose differs from frame 1 by at least this much at some joint [deg].
_TPOSE_JUMP_DEG = 20.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class ConvertConfig:
    """How BVH files become a pair clip.

    Attributes:
      fps: target frame rate [1/s]; None keeps the source rate.
      units: file units: ``auto`` (from a plausible standing height), ``m``, ``cm``, ``mm``, ``inch``,
        or ``cmu`` (1/0.45 inch = 0.05644 m per unit, CMU's BVH conversion).
      skip_frames: leading frames to drop, or ``"auto"`` (frame 0 where it is a T-pose).
      end_frame: the file's frame (0-based) the clip ends before, or None for the last frame: the clip
        is the file's frames ``skip_frames:end_frame``, taken before resampling to `fps`.
      skeleton: ``smplh52`` (or its alias ``smplh22``): map a CMU file onto smplh52's 22 body joints;
        ``cmu31``: keep a CMU file's 31 joints; ``source``: keep the file's own joints, whatever they are.
      up: the file's up axis, ``y`` (most BVH) or ``z``.
      floor: ``each`` (each person's lowest ankle/toe joint on z = 0), ``shared`` (one offset for both
        persons, the lower one on z = 0) or ``none``.
    """

    fps: float | None = 20.0
    units: str = "auto"
    skip_frames: int | str = "auto"
    end_frame: int | None = None
    skeleton: str = "smplh52"
    up: str = "y"
    floor: str = "each"

    def __post_init__(self) -> None:
        if self.fps is not None and (
            not isinstance(self.fps, int | float) or not math.isfinite(self.fps) or self.fps <= 0
        ):
            raise InputError(f"fps must be a positive number (or None for the source rate), got {self.fps!r}")
        if self.units not in UNIT_CHOICES:
            raise InputError(f"units must be one of {', '.join(UNIT_CHOICES)}, got {self.units!r}")
        if self.skip_frames != "auto" and (
            isinstance(self.skip_frames, bool) or not isinstance(self.skip_frames, int) or self.skip_frames < 0
        ):
            raise InputError(f"skip_frames must be 'auto' or a whole number >= 0, got {self.skip_frames!r}")
        if self.end_frame is not None and (
            isinstance(self.end_frame, bool) or not isinstance(self.end_frame, int) or self.end_frame < 1
        ):
            raise InputError(f"end_frame must be a whole number >= 1 (or None for the last frame), "
                             f"got {self.end_frame!r}")
        if self.skeleton not in SKELETON_CHOICES:
            raise InputError(f"skeleton must be one of {', '.join(SKELETON_CHOICES)}, got {self.skeleton!r}")
        if self.up not in UP_AXES:
            raise InputError(f"up must be one of {', '.join(UP_AXES)}, got {self.up!r}")
        if self.floor not in FLOOR_CHOICES:
            raise InputError(f"floor must be one of {', '.join(FLOOR_CHOICES)}, got {self.floor!r}")


def is_cmu(motion: BvhMotion) -> bool:
    """True where the file's joints are those of the CMU BVH conversion (``cmu31``)."""
    h = motion.hierarchy
    return h.names == CMU31.joint_names and h.parents == CMU31.parents


def is_tpose_frame(motion: BvhMotion, frame: int = 0) -> bool:
    """True where `frame` is a rest/T-pose written by a conversion rather than captured motion.

    Such a frame has only whole-degree rotation values (a conversion writes them by hand, e.g. CMU's
    ``-21 0 0 ... 21 ...``; an all-zero rest pose counts too) and jumps by more than 20 degrees at some
    joint to the next frame. Captured motion has fractional angles and moves smoothly.
    """
    h = motion.hierarchy
    if motion.num_frames < frame + 2:
        return False
    rot_cols = [
        int(h.channel_starts[j]) + k
        for j, ch in enumerate(h.channels)
        for k, c in enumerate(ch)
        if c in ROTATION_CHANNELS
    ]
    v = motion.values[frame, rot_cols]
    if not np.array_equal(v, np.round(v)):
        return False
    q = local_rotations(motion.slice_frames(frame, frame + 2))
    dot = np.abs(np.sum(q[0] * q[1], axis=-1)).clip(0.0, 1.0)
    return bool(np.degrees(2 * np.arccos(dot)).max(initial=0.0) > _TPOSE_JUMP_DEG)


def standing_height(motion: BvhMotion, *, up: str, start: int = 0) -> float:
    """Standing height [file units]: vertical extent of joints and End Sites in the rest pose (all
    rotation channels zero), or in frame `start` where the rest pose is not upright (flatter)."""
    rest = vertical_extent(motion.hierarchy.rest_positions(end_sites=True), up)
    frame = vertical_extent(bvh_positions(motion.slice_frames(start, start + 1), end_sites=True)[0], up)
    return rest if rest >= 0.5 * frame else frame


@dataclasses.dataclass(frozen=True)
class _Person:
    positions_m: np.ndarray  # (M, J_src, 3) Z up [m], before the floor shift
    units: str
    scale: float
    height_m: float


def _person(motion: BvhMotion, *, config: ConvertConfig, skip: int, what: str) -> _Person:
    height = standing_height(motion, up=config.up, start=skip)
    units = guess_units(height, what=what) if config.units == "auto" else config.units
    check_height(height, units, what=what)
    scale = unit_scale(units)
    quat = local_rotations(motion)[skip : config.end_frame]
    trans = local_translations(motion)[skip : config.end_frame]
    if config.fps is not None and abs(config.fps * motion.frame_time - 1.0) > 1e-6:
        quat, trans = resample_local(quat, trans, frame_time=motion.frame_time, fps=config.fps)
    pos = forward_kinematics(motion.hierarchy, quat, trans).positions
    pos_w = up_to_z(pos * scale, config.up)
    return _Person(pos_w, units, scale, height * scale)


def _target_skeleton(motion: BvhMotion, config: ConvertConfig, name: str, scale: float) -> tuple[
        Skeleton, np.ndarray, bool]:
    """(output skeleton, (J,) source joint of each output joint, body_only); `scale` [m per file unit]
    brings a generic skeleton's rest offsets to metres."""
    h = motion.hierarchy
    cmu = is_cmu(motion)
    if config.skeleton in ("smplh52", "smplh22"):
        if not cmu:
            raise SkeletonError(
                f"{name}: cannot map this BVH's {h.num_joints} joints ({', '.join(h.names[:6])}, ...) onto "
                f"smplh52: only CMU BVH files (joints of cmu31) have a built-in mapping; pass "
                "--skeleton source (a scene: actor.skeleton = \"source\") to keep the file's own joints"
            )
        return SMPLH22, joint_map(CMU31, SMPLH22, CMU31_TO_SMPLH22), True
    if config.skeleton == "cmu31":
        if not cmu:
            raise SkeletonError(f"{name}: --skeleton cmu31 needs a CMU BVH file; its joints are {list(h.names)}")
        return CMU31, np.arange(CMU31.num_joints), True
    if cmu:  # source: CMU's fingers were not captured (its README), so the clip stays body-only
        return CMU31, np.arange(CMU31.num_joints), True
    rest = up_to_z(h.offsets * scale, config.up)
    rest[0] = 0.0
    skel = Skeleton.from_names(f"bvh:{name}", h.names, h.parents, rest_offsets=rest)
    return skel, np.arange(h.num_joints), not skel.has_hands


def _floor_height(positions_m: np.ndarray, skeleton: Skeleton) -> float:
    """The floor's height [m] under joint positions (N, J, 3): the lowest ankle or toe joint, or, for a
    foot without a toe joint, its lowest ankle less ``ANKLE_HEIGHT`` (the sole the humanoid gets)."""
    lows = []
    for ankle, toe in zip(skeleton.ankles, skeleton.toes, strict=True):
        if toe == ankle:
            lows.append(float(positions_m[:, ankle, 2].min()) - ANKLE_HEIGHT)
        else:
            lows.append(float(positions_m[:, [ankle, toe], 2].min()))
    return min(lows)


def convert_motions(
    actor: BvhMotion,
    reactor: BvhMotion | None = None,
    *,
    config: ConvertConfig = ConvertConfig(),  # noqa: B008 (frozen, immutable)
    name: str = "clip",
    sources: tuple[str, ...] = (),
    provenance_fields: Mapping[str, Any] | None = None,
) -> PairClip:
    """Two synchronized BVH motions (or one) as a pair clip [m], Z up, feet on z = 0.

    Args:
      actor, reactor: the two persons; `reactor` None gives an actor-only clip.
      config: units, rate, skipped frames, skeleton, up axis and floor (see :class:`ConvertConfig`).
      name: names a generic skeleton ``bvh:<name>`` (``--skeleton source`` on a non-CMU file).
      sources: the file paths, for the provenance record.
      provenance_fields: more fields for the ``convert`` record in ``meta["history"]``.

    Raises:
      InputError: unsynchronized files, a clip left empty by ``skip_frames``, units that cannot be guessed.
      SkeletonError: files with different joints, or joints that cannot be mapped onto `config.skeleton`.
    """
    motions = [actor] if reactor is None else [actor, reactor]
    roles = ("actor", "reactor")
    if reactor is not None:
        ha, hr = actor.hierarchy, reactor.hierarchy
        if ha.names != hr.names or ha.parents != hr.parents:
            diff = next(
                (
                    f"joint {j}: {a!r} vs {b!r}"
                    for j, (a, b) in enumerate(zip(ha.names, hr.names, strict=False))
                    if a != b
                ),
                f"{ha.num_joints} vs {hr.num_joints} joints",
            )
            raise SkeletonError(f"the actor's and the reactor's BVH must have the same joints; they differ ({diff})")
        if actor.num_frames != reactor.num_frames:
            raise InputError(
                f"the actor's and the reactor's BVH must be synchronized, frame for frame: the actor has "
                f"{actor.num_frames} frames, the reactor {reactor.num_frames}"
            )
        if abs(actor.frame_time - reactor.frame_time) > 1e-6 * actor.frame_time:
            raise InputError(
                f"the actor's and the reactor's BVH must have the same frame time, got "
                f"{actor.frame_time:g} s and {reactor.frame_time:g} s"
            )
    if config.skip_frames == "auto":
        skip = int(any(is_tpose_frame(m) for m in motions))
    else:
        skip = int(config.skip_frames)
    end = actor.num_frames if config.end_frame is None else min(config.end_frame, actor.num_frames)
    if skip >= end:
        raise InputError(f"the frames {skip}:{end} leave none of the {actor.num_frames} in the file "
                         f"(skip_frames={config.skip_frames!r}, end_frame={config.end_frame!r})")

    people = [_person(m, config=config, skip=skip, what=f"the {r}") for m, r in zip(motions, roles, strict=False)]
    if len({p.units for p in people}) > 1:
        raise InputError(
            "the actor's and the reactor's BVH seem to use different units ("
            + ", ".join(f"{r}: {p.units}" for r, p in zip(roles, people, strict=False))
            + "); pass --units explicitly"
        )
    skeleton, src_idx, body_only = _target_skeleton(actor, config, name, people[0].scale)
    joints = [p.positions_m[:, src_idx] for p in people]
    lows = [_floor_height(x, skeleton) for x in joints]
    if config.floor == "shared":
        shifts = [min(lows)] * len(joints)
    elif config.floor == "each":
        shifts = lows
    else:
        shifts = [0.0] * len(joints)
    joints = [x - np.asarray([0.0, 0.0, s]) for x, s in zip(joints, shifts, strict=True)]

    fps = config.fps if config.fps is not None else actor.fps
    record = {
        "sources": [str(s) for s in sources],
        "units": people[0].units,
        "units_asked": config.units,
        "scale_m_per_unit": people[0].scale,
        "up": config.up,
        "skip_frames": skip,
        "skip_frames_asked": config.skip_frames,
        "end_frame": end,
        "source_fps": actor.fps,
        "source_frames": actor.num_frames,
        "fps": fps,
        "frames": int(joints[0].shape[0]),
        "source_skeleton": "cmu31" if is_cmu(actor) else "bvh",
        "skeleton": skeleton.name,
        "floor": config.floor,
        "floor_offset_m": [-s for s in shifts],
        "height_m": [p.height_m for p in people],
        **dict(provenance_fields or {}),
    }
    clip = PairClip(
        actor=joints[0].astype(np.float32),
        skeleton=skeleton,
        fps=fps,
        body_only=body_only,
        reactor=joints[1].astype(np.float32) if len(joints) > 1 else None,
    )
    return clip.with_record("convert", **record)


def convert_bvh(
    actor_path: str | os.PathLike,
    reactor_path: str | os.PathLike | None = None,
    *,
    config: ConvertConfig = ConvertConfig(),  # noqa: B008 (frozen, immutable)
    provenance_fields: Mapping[str, Any] | None = None,
) -> PairClip:
    """Reads one or two BVH files and converts them (see :func:`convert_motions`).

    A generic skeleton (``skeleton="source"`` on a non-CMU file) is named ``bvh:<actor file stem>``.
    """
    paths = [Path(actor_path)] + ([Path(reactor_path)] if reactor_path is not None else [])
    motions = [read_bvh(p) for p in paths]
    return convert_motions(
        motions[0],
        motions[1] if len(motions) > 1 else None,
        config=config,
        name=paths[0].stem,
        sources=tuple(str(p) for p in paths),
        provenance_fields=provenance_fields,
    )
