"""The SIM keys of a tracked clip (docs/formats.md) and the STATS.json report of `remos-sim track`."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from remos_sim.capsules import body_capsules
from remos_sim.physics import plausibility as pl
from remos_sim.physics.contacts import HAND_PARTS, summarize_contacts
from remos_sim.physics.tracker import GRAVITY, TrackResult

PERSONS = ("actor", "reactor")


def sim_arrays(result: TrackResult) -> dict[str, np.ndarray]:
    """The keys `track` adds to a motion file."""
    out: dict[str, np.ndarray] = {}
    for i in range(result.num_persons):
        who = PERSONS[i]
        out[f"{who}_sim"] = result.sim_positions[i].astype(np.float32)
        out[f"{who}_qpos"] = result.qpos[i].astype(np.float64)
        out[f"{who}_target_qpos"] = result.target_qpos[i].astype(np.float64)
        out[f"{who}_residual_wrench"] = result.residual_wrench[i].astype(np.float32)
    out["scene_mjcf"] = np.asarray(result.scene_xml)
    out["sim_unstable_frame"] = np.asarray(result.unstable_frame, dtype=np.int32)
    out.update(result.contacts.arrays())
    return out


def sample_arrays(results: Sequence[TrackResult]) -> dict[str, np.ndarray]:
    """Extra keys for ``--samples``: every reactor sample's simulation, stacked (S, ...)."""
    return {
        "reactor_samples_sim": np.stack([r.sim_positions[1] for r in results]).astype(np.float32),
        "reactor_samples_qpos": np.stack([r.qpos[1] for r in results]),
        "reactor_samples_residual_wrench": np.stack([r.residual_wrench[1] for r in results]).astype(np.float32),
        "reactor_samples_unstable_frame": np.asarray([r.unstable_frame for r in results], dtype=np.int32),
    }


def _stats(x: np.ndarray) -> dict[str, float]:
    x = np.asarray(x, dtype=np.float64)
    return {"mean": float(x.mean()) if x.size else 0.0, "max": float(x.max()) if x.size else 0.0}


def track_stats(result: TrackResult, skeleton) -> dict:
    """The plausibility metrics (SPEC names) of the input and the simulation, tracking, residuals,
    contacts and stability, JSON-ready."""
    P = result.num_persons
    inputs = [result.input_positions[i] for i in range(P)]
    sims = [result.sim_positions[i] for i in range(P)]
    N = sims[0].shape[0]
    valid = slice(0, result.unstable_frame if result.unstable_frame >= 0 else N)
    tracking = {}
    for i in range(P):
        bw = result.mass[i] * GRAVITY
        F = np.linalg.norm(result.residual_wrench[i, valid, :3], axis=-1)
        T = np.linalg.norm(result.residual_wrench[i, valid, 3:], axis=-1)
        err = pl.tracking_error_mm(sims[i][valid], inputs[i][valid])
        tracking[PERSONS[i]] = {
            "tracking_error_mm": _stats(err),
            "tracked_share": pl.tracked_share(sims[i], inputs[i]),
            "residual_force_n": _stats(F),
            "residual_force_share_of_weight": _stats(F / bw),
            "residual_torque_nm": _stats(T),
            "retarget_residual_mm": _stats(result.retarget_residual_mm[i]),
            "mass_kg": float(result.mass[i]),
            "fall_frame": int(result.fall_frame[i]),
        }
    caps = body_capsules(skeleton)
    hand_names = [n for n, p in zip(caps.names, caps.part, strict=True) if p in HAND_PARTS]
    cfg = result.config
    return {
        "frames": int(N),
        "fps": result.fps,
        "persons": list(PERSONS[:P]),
        "kinematic": pl.motion_report(inputs, skeleton),
        "simulated": pl.motion_report(sims, skeleton),
        "tracking": tracking,
        "contacts": summarize_contacts(result.contacts, num_frames=N, hand_names=hand_names),
        "stability": {
            "unstable_frame": int(result.unstable_frame),
            "stable": result.unstable_frame < 0,
            "falls": {PERSONS[i]: int(result.fall_frame[i]) for i in range(P)},
        },
        "timing": {
            "sim_seconds": result.sim_seconds,
            "wall_seconds": result.wall_seconds,
            "real_time_factor": result.sim_seconds / max(result.wall_seconds, 1e-9),
        },
        "config": {"residual": cfg.residual, "timestep": cfg.timestep, "control_hz": cfg.control_hz,
                   "inverse_dynamics": cfg.inverse_dynamics, "kp_scale": cfg.kp_scale},
    }
