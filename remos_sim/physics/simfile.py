"""The SIM keys of a tracked clip (docs/formats.md), the STATS.json report, and :func:`track_to_sim`:
what ``remos-sim track PAIR.npz -o SIM.npz --stats STATS.json`` does, as a library function."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from remos_sim.capsules import body_capsules
from remos_sim.errors import InputError
from remos_sim.motion.clip import PERSONS
from remos_sim.physics import plausibility as pl
from remos_sim.physics.contacts import HAND_PARTS, summarize_contacts
from remos_sim.physics.fidelity import clip_planned_contacts, contact_fidelity
from remos_sim.physics.ground import scene_sole_model, simulated_heights
from remos_sim.physics.tracker import GRAVITY, TrackConfig, TrackResult, track, track_batch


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
    contacts and stability, JSON-ready.

    The tracking error and residual statistics cover the frames before ``stability.unstable_frame``
    (all frames of a stable run); after an instability the simulation repeats its last stable frame,
    which ``tracked_share`` and :attr:`TrackResult.tracking_error_mm` (every frame) do count.
    """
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
    import mujoco

    # One ground geometry for both measures: the simulated humanoids' soles and ground-colliding capsules,
    # posed from joint positions for the input and from the simulated geom poses for the simulation.
    model = mujoco.MjModel.from_xml_string(result.scene_xml)
    soles = [scene_sole_model(model, i, skeleton) for i in range(P)]
    heights = [simulated_heights(model, i, skeleton, result.qpos[i]) for i in range(P)]
    caps = body_capsules(skeleton)
    hand_names = [n for n, p in zip(caps.names, caps.part, strict=True) if p in HAND_PARTS]
    cfg = result.config
    return {
        "frames": int(N),
        "fps": result.fps,
        "persons": list(PERSONS[:P]),
        "kinematic": pl.motion_report(inputs, skeleton, soles=soles),
        "simulated": pl.motion_report(sims, skeleton, heights=heights),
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


def sim_clip(clip, result: TrackResult, *, sample_results: Sequence[TrackResult] | None = None,
             record: dict | None = None):
    """(SIM clip, STATS dict) of a tracked :class:`~remos_sim.motion.clip.PairClip`.

    The SIM clip keeps every key of `clip` and adds the SIM keys of `result` (and, with
    `sample_results`, the stacked ``reactor_samples_*`` keys) and a ``track`` provenance record
    holding `record` and whether the run stayed stable. Where the clip plans contacts (a synthetic
    clip's ``meta["contacts"]``), the stats add ``contact_fidelity`` (and each ``samples[s]`` its own):
    :func:`~remos_sim.physics.fidelity.contact_fidelity` of the simulated contacts, counts and shares.
    """
    extras = dict(clip.extras)
    extras.update(sim_arrays(result))
    stats = track_stats(result, clip.skeleton)
    planned = clip_planned_contacts(clip) if "contacts" in (clip.meta or {}) else None

    def fidelity(r: TrackResult) -> dict:
        return contact_fidelity(r.contacts, planned, num_frames=clip.num_frames, fps=clip.fps,
                                skeleton=clip.skeleton).to_dict()

    if planned is not None:
        stats["contact_fidelity"] = fidelity(result)
    if sample_results is not None:
        extras.update(sample_arrays(sample_results))
        # Every sample's statistics (sample 0's are the top level's), so that a report covers them all; the
        # run's timing and settings only once, at the top.
        per = [stats if r is result else track_stats(r, clip.skeleton) for r in sample_results]
        stats["samples"] = [{k: v for k, v in st.items() if k not in ("timing", "config")} for st in per]
        if planned is not None:
            for entry, r in zip(stats["samples"], sample_results, strict=True):
                entry["contact_fidelity"] = fidelity(r)
    out = clip.replace(extras=extras).with_record("track", **(record or {}), stable=result.unstable_frame < 0)
    return out, stats


def _config_record(config: TrackConfig) -> dict:
    h = config.humanoid
    return {"residual": config.residual, "timestep": config.timestep, "control_hz": config.control_hz,
            "kp_scale": config.kp_scale, "inverse_dynamics": config.inverse_dynamics,
            "damping_ratio": h.damping_ratio, "touch": config.touch}


def track_to_sim(clip, config: TrackConfig | None = None, *, samples: bool = False, workers: int = 1,
                 backend: str = "mujoco", device: str | None = None, record: dict | None = None, touch=None):
    """Tracks a clip as ``remos-sim track`` does: (SIM clip, STATS dict).

    Args:
      clip: a :class:`~remos_sim.motion.clip.PairClip` (a pair, or an actor-only clip: one humanoid).
      config: tracker settings (default ``TrackConfig()``).
      samples: also track every reactor sample (``reactor_samples``, S of them) against the actor;
        sample 0 is ``reactor``, so its run gives the SIM keys and the stats, and every run adds the
        ``reactor_samples_*`` keys and one ``stats["samples"]`` entry (that run's full statistics).
      workers: processes for the sample runs (:func:`~remos_sim.physics.tracker.track_batch`, forked
        workers; the control loop holds the GIL, so threads would not help); 1 runs them here.
      backend: ``mujoco`` (MuJoCo C, :func:`~remos_sim.physics.tracker.track`) or ``mjwarp`` (MuJoCo
        Warp, :func:`~remos_sim.physics.mjwarp_backend.track_clips_mjwarp`: the samples run as the worlds
        of one batch; plain PD + residual, ``config.inverse_dynamics`` is not used).
      device: the Warp device of the ``mjwarp`` backend (None: a GPU where there is one, else the CPU).
      record: extra fields of the ``track`` provenance record (default: the tracker settings).
      touch: the reactor's touch plan for contact-aware retargeting (a ``TouchPlan``, e.g. the one its
        sampling was guided with); None: ``config.touch``.

    Raises:
      InputError: `samples` on a clip without reactor samples, `workers` < 1, an unknown backend.
    """
    cfg = config or TrackConfig()
    if workers < 1:
        raise InputError(f"workers must be at least 1, got {workers}")
    if backend not in ("mujoco", "mjwarp"):
        raise InputError(f"backend must be mujoco or mjwarp, got {backend!r}")
    rec = dict(record) if record is not None else _config_record(cfg)
    rec.setdefault("backend", backend)
    if samples and clip.reactor_samples is None:
        raise InputError("tracking the samples was asked for, but the clip has no reactor_samples")
    if backend == "mjwarp":
        if cfg.touch != "none" or touch is not None:
            raise InputError("contact-aware retargeting (touch planned) runs on the mujoco backend, not mjwarp")
        from remos_sim.physics.mjwarp_backend import MjwarpConfig, track_clips_mjwarp

        warp = MjwarpConfig(device=device)
        if not samples:
            return sim_clip(clip, track_clips_mjwarp([clip], cfg, backend=warp)[0], record=rec)
        S = len(clip.reactor_samples)
        results = track_clips_mjwarp([clip] * S, cfg, backend=warp, samples=list(range(S)))
    elif not samples:
        return sim_clip(clip, track(clip, cfg, touch=touch), record=rec)
    else:
        S = len(clip.reactor_samples)
        # One clip per sample, that sample as the reactor: what `track(clip, sample=s)` tracks, and small to
        # send to a worker process (no extras, no other samples).
        meta = {"contacts": clip.meta["contacts"]} if "contacts" in (clip.meta or {}) else {}  # config.touch
        per = [clip.replace(reactor=clip.reactor_samples[s], reactor_samples=None, extras={}, meta=meta)
               for s in range(S)]
        results = track_batch(per, cfg, threads=workers, touch=touch)
    rec.setdefault("samples", S)
    return sim_clip(clip, results[0], sample_results=results, record=rec)
