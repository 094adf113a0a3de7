"""Physical plausibility metrics (SPEC "Metrics") on joint-position arrays.

Ground penetration, floating and foot skating are measured on the geometry that meets the ground in
the simulation (:mod:`remos_sim.physics.ground`): the humanoid's box soles and the body capsules that
collide with the floor (not the foot and shin capsules). For joint positions the soles are posed
from the ankle and toe joints (:func:`~remos_sim.physics.ground.kinematic_heights`); for a simulated
humanoid pass the heights of its geom poses (:func:`~remos_sim.physics.ground.simulated_heights`) as
``heights``, so both are measured on one geometry. Inter-person penetration uses the body capsules of
:func:`remos_sim.capsules.body_capsules`. Lengths are reported in mm unless a name says otherwise.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from remos_sim.capsules import body_capsules
from remos_sim.errors import InputError
from remos_sim.physics.ground import GroundHeights, SoleModel, kinematic_heights
from remos_sim.skeleton import Skeleton

FLOAT_TOLERANCE = 0.005  # [m] SPEC: floating above a 5 mm tolerance
FOOT_CONTACT_HEIGHT = 0.01  # [m] a foot whose sole's lowest point is below this is on the ground
TRACKED_DISTANCE = 0.5  # [m] PHC's rule: a frame is tracked within 0.5 m mean joint deviation


def capsule_lowest(positions: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """(..., C) lowest z [m] of each body capsule for joint positions (..., J, 3) (all capsules, feet included)."""
    caps = body_capsules(skeleton)
    p0, p1 = caps.segments(np.asarray(positions, dtype=np.float64))
    return np.minimum(p0[..., 2], p1[..., 2]) - caps.radius


def _heights(positions, skeleton: Skeleton, soles: SoleModel | None, heights: GroundHeights | None) -> GroundHeights:
    return heights if heights is not None else kinematic_heights(positions, skeleton, soles)


def ground_penetration_mm(positions: np.ndarray, skeleton: Skeleton, *, soles: SoleModel | None = None,
                          heights: GroundHeights | None = None) -> np.ndarray:
    """(N,) depth of the lowest ground-colliding point below the ground per frame [mm] (0 where above).

    Args:
      positions: (N, J, 3) world joint positions [m].
      soles: the person's soles (None: estimated from `positions`, see ``kinematic_heights``).
      heights: precomputed ground heights (e.g. ``simulated_heights``); then `positions` and `soles`
        are not used.
    """
    return np.maximum(0.0, -_heights(positions, skeleton, soles, heights).lowest_z) * 1000.0


def floating_mm(positions: np.ndarray, skeleton: Skeleton, *, tolerance: float = FLOAT_TOLERANCE,
                soles: SoleModel | None = None, heights: GroundHeights | None = None) -> np.ndarray:
    """(N,) height of the lowest ground-colliding point above the ground beyond `tolerance` [m], per
    frame [mm] (arguments as :func:`ground_penetration_mm`)."""
    return np.maximum(0.0, _heights(positions, skeleton, soles, heights).lowest_z - tolerance) * 1000.0


def foot_skating_mm(positions: np.ndarray, skeleton: Skeleton, *, contact_height: float = FOOT_CONTACT_HEIGHT,
                    soles: SoleModel | None = None, heights: GroundHeights | None = None) -> np.ndarray:
    """(K,) horizontal displacement [mm] of a foot (mean of ankle and toe) over two frames, for every
    pair of consecutive frames in which that foot is on the ground (its sole's lowest point below
    `contact_height`) in both. `positions` give the feet; `soles`/`heights` as :func:`ground_penetration_mm`."""
    x = np.asarray(positions, dtype=np.float64)
    on_ground = _heights(x, skeleton, soles, heights).sole_z < contact_height  # (N, 2)
    out = []
    for side in range(2):
        a, t = skeleton.ankles[side], skeleton.toes[side]
        foot = 0.5 * (x[:, a, :2] + x[:, t, :2])
        both = on_ground[1:, side] & on_ground[:-1, side]
        out.append(np.linalg.norm(foot[1:] - foot[:-1], axis=-1)[both])
    return np.concatenate(out) * 1000.0


def inter_person_penetration_mm(actor: np.ndarray, reactor: np.ndarray, skeleton: Skeleton, *,
                                exclude: np.ndarray | None = None) -> np.ndarray:
    """(N,) deepest capsule overlap between the two persons per frame [mm] (0 where apart).

    `exclude`: (N, C, C) bool actor x reactor capsule pairs left out (e.g. the pairs a planned touch
    calls for, :func:`~remos_sim.physics.fidelity.planned_pairs_mask`: what passes through the other
    person apart from the touches the interaction calls for)."""
    depth = -body_capsules(skeleton).surface_distance(actor, reactor)  # (N, C, C)
    if exclude is not None:
        if exclude.shape != depth.shape:
            raise InputError(f"exclude must be {depth.shape} (frames, capsules, capsules), got {exclude.shape}")
        depth = np.where(exclude, 0.0, depth)
    return np.maximum(0.0, depth.max(axis=(1, 2))) * 1000.0


def tracking_error_mm(sim: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(N,) mean joint distance between simulated and target joint positions per frame [mm]."""
    return np.linalg.norm(np.asarray(sim) - np.asarray(target), axis=-1).mean(axis=-1) * 1000.0


def tracked_share(sim: np.ndarray, target: np.ndarray, *, distance: float = TRACKED_DISTANCE) -> float:
    """Share of frames whose mean joint deviation is within `distance` [m] (PHC's success rule)."""
    return float((tracking_error_mm(sim, target) <= distance * 1000.0).mean())


def _stats(x: np.ndarray) -> dict[str, float]:
    x = np.asarray(x, dtype=np.float64)
    if x.size == 0:
        return {"mean": 0.0, "max": 0.0}
    return {"mean": float(x.mean()), "max": float(x.max())}


def person_report(positions: np.ndarray, skeleton: Skeleton, *, soles: SoleModel | None = None,
                  heights: GroundHeights | None = None) -> dict:
    """Ground penetration, floating and foot skating of one person [mm] (mean and max); `soles` and
    `heights` as :func:`ground_penetration_mm` (computed once for the three)."""
    h = _heights(positions, skeleton, soles, heights)
    return {
        "ground_penetration_mm": _stats(ground_penetration_mm(positions, skeleton, heights=h)),
        "floating_mm": _stats(floating_mm(positions, skeleton, heights=h)),
        "foot_skating_mm": _stats(foot_skating_mm(positions, skeleton, heights=h)),
    }


def motion_report(persons: list[np.ndarray], skeleton: Skeleton, *, soles: Sequence[SoleModel | None] | None = None,
                  heights: Sequence[GroundHeights | None] | None = None) -> dict:
    """Per-person reports plus the inter-person penetration [mm] where there are two persons.

    `soles` and `heights` give one entry (or None) per person, as :func:`person_report`.
    """
    names = ("actor", "reactor")
    soles = list(soles) if soles is not None else [None] * len(persons)
    heights = list(heights) if heights is not None else [None] * len(persons)
    out: dict = {names[i]: person_report(p, skeleton, soles=soles[i], heights=heights[i])
                 for i, p in enumerate(persons)}
    if len(persons) == 2:
        out["inter_person_penetration_mm"] = _stats(inter_person_penetration_mm(persons[0], persons[1], skeleton))
    return out


# The contact-fidelity keys of a reaction report (physics.fidelity): simulated, and kinematic (``kin_``).
FIDELITY_KEYS = ("contact_recall_near", "contact_recall_touch", "contact_precision_near", "contact_precision_touch")


@dataclasses.dataclass(frozen=True, eq=False)
class ReactionPhysics:
    """What :func:`reaction_physics` measured.

    Attributes:
      report: the flat metrics (:func:`reaction_report`).
      track: the MuJoCo run of the pair's body joints.
      fidelity, kinematic_fidelity: contact fidelity of the simulation and of the input joints against
        the reference contacts (None where no reference was given).
    """

    report: dict[str, float]
    track: Any
    fidelity: Any = None
    kinematic_fidelity: Any = None


def reaction_physics(actor: np.ndarray, reactor: np.ndarray, skeleton: Skeleton, fps: float, *,
                     soles_from: np.ndarray | None = None, config=None, planned=None,
                     fidelity=None, hands: bool = False, touch=None) -> ReactionPhysics:
    """The physical metrics of one reaction, kinematic and simulated (means over frames; SPEC names),
    and whether the simulation went unstable or the reactor fell (1.0 or 0.0: a fall dominates the
    mean tracking error, so read the two together).

    The pair's body joints (N, J, 3) [m] are tracked together in MuJoCo (:func:`track_arrays`, with
    `config`; `hands`: all joints, on humanoids with fingers, where `skeleton` has them: a grasp
    needs them, the body humanoid's hand is one capsule); the reactor's residual root force [N],
    torque [N m] and tracking error [mm] (on the body joints) come from that run, its ground
    penetration, floating, foot skating and the inter-person penetration [mm] from the input. Ground
    measures use the soles of the person `soles_from` (N, J, 3) (e.g. the ground-truth reactor), so
    that a reaction sinking or floating as a whole is seen; None: the reactor's own soles.

    `planned`: reference contacts (:class:`~remos_sim.physics.fidelity.PlannedContact`, e.g.
    :func:`reference_contacts`); with them the report adds ``inter_person_penetration_unplanned_mm`` (the
    inter-person penetration apart from the planned touches' own capsule pairs, within the recall's
    +-0.15 s) and :data:`FIDELITY_KEYS` (the simulation on the
    body humanoids) and the same keys prefixed ``kin_`` (the input joints, fingers included), NaN
    where undefined (nothing planned, no touch); `fidelity`: a FidelityConfig.

    `touch`: the reactor's touch plan for contact-aware retargeting (a
    :class:`~remos_sim.guidance.seek.TouchPlan` over the clip's frames, e.g. the one its sampling was guided
    with, or planned contacts; see :func:`~remos_sim.physics.tracker.track_arrays`), as the pipeline tracks
    (``physics.simfile.track_to_sim``); None: plain retargeting.
    """
    from remos_sim.physics.ground import sole_model
    from remos_sim.physics.mjcf import person_geometry
    from remos_sim.physics.tracker import track_arrays
    from remos_sim.skeleton import body_skeleton

    body = skeleton.body_indices
    sk = body_skeleton(skeleton)
    a, r = (np.asarray(x, np.float64)[:, body] for x in (actor, reactor))
    soles = None if soles_from is None else sole_model(person_geometry(sk, np.asarray(soles_from, np.float64)[:, body]))
    h = _heights(r, sk, soles, None)
    skate = foot_skating_mm(r, sk, heights=h)
    full = hands and skeleton.has_hands
    sk_sim = skeleton if full else sk
    res = track_arrays([np.asarray(actor, np.float64), np.asarray(reactor, np.float64)] if full else [a, r],
                       sk_sim, fps, config, touch=touch)
    on_body = res.sim_positions[1][:, body] if full else res.sim_positions[1]
    out = {
        "inter_person_penetration_mm": float(inter_person_penetration_mm(a, r, sk).mean()),
        "ground_penetration_mm": float(ground_penetration_mm(r, sk, heights=h).mean()),
        "floating_mm": float(floating_mm(r, sk, heights=h).mean()),
        "foot_skating_mm": float(np.mean(skate)) if len(skate) else 0.0,
        "residual_force_N": float(np.linalg.norm(res.residual_wrench[1, 1:, :3], axis=-1).mean()),
        "residual_torque_Nm": float(np.linalg.norm(res.residual_wrench[1, 1:, 3:], axis=-1).mean()),
        "tracking_error_mm": float(tracking_error_mm(on_body, r).mean()),
        "unstable": float(res.unstable_frame >= 0),  # averaged over samples: the share of unstable runs
        "fell": float(res.fall_frame[1] >= 0),  # ... and of runs where the reactor fell (TrackConfig.fall_distance)
    }
    if planned is None:
        return ReactionPhysics(out, res)
    from remos_sim.physics import fidelity as fd

    N = a.shape[0]
    # Penetration apart from the planned touches' own parts (a grasp's or push's overlap of the capsules,
    # which the references themselves have: 7-14 mm on the synthetic handshakes), within the recall's window.
    outside = fd.planned_pairs_mask(planned, num_frames=N, fps=fps, skeleton=sk, config=fidelity)
    out["inter_person_penetration_unplanned_mm"] = float(inter_person_penetration_mm(a, r, sk, exclude=outside).mean())
    sim = fd.contact_fidelity(res.contacts, planned, num_frames=N, fps=fps, skeleton=sk_sim, config=fidelity)
    kin_touches = fd.kinematic_touches(actor, reactor, skeleton, fidelity)
    kin = fd.contact_fidelity(kin_touches, planned, num_frames=N, fps=fps, skeleton=skeleton, config=fidelity)
    for key in FIDELITY_KEYS:
        attr = key.removeprefix("contact_")
        out[key] = float(getattr(sim, attr))
        out["kin_" + key] = float(getattr(kin, attr))
    return ReactionPhysics(out, res, sim, kin)


def reaction_report(actor: np.ndarray, reactor: np.ndarray, skeleton: Skeleton, fps: float, *,
                    soles_from: np.ndarray | None = None, config=None, planned=None,
                    hands: bool = False, touch=None) -> dict[str, float]:
    """The metrics of :func:`reaction_physics` (same arguments) as a flat dict."""
    return reaction_physics(actor, reactor, skeleton, fps, soles_from=soles_from, config=config,
                            planned=planned, hands=hands, touch=touch).report


def reference_contacts(clip, config=None, *, hands: bool = False) -> list:
    """The reference contacts of a pair clip for the contact fidelity: a synthetic clip's planned contacts
    (``meta["contacts"]``), else the hand contacts (near or MuJoCo) that the clip's own reactor makes
    when the pair's body joints (`hands`: all joints, as :func:`reaction_physics`) are tracked with
    `config` (a real pair); [] for a clip without reactor."""
    from remos_sim.physics import fidelity as fd
    from remos_sim.physics.tracker import track_arrays
    from remos_sim.skeleton import body_skeleton

    if "contacts" in (clip.meta or {}):
        return fd.clip_planned_contacts(clip)
    if clip.reactor is None:
        return []
    full = hands and clip.skeleton.has_hands
    joints = np.arange(clip.skeleton.num_joints) if full else clip.skeleton.body_indices
    sk = clip.skeleton if full else body_skeleton(clip.skeleton)
    res = track_arrays([np.asarray(clip.actor, np.float64)[:, joints], np.asarray(clip.reactor, np.float64)[:, joints]],
                       sk, clip.fps, config)
    return fd.observed_contacts(res.contacts, num_frames=clip.num_frames, skeleton=sk)
