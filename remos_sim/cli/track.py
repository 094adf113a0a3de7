"""remos-sim track: retarget both persons onto MuJoCo humanoids, track them with PD control, record contacts."""

from __future__ import annotations

import argparse

from remos_sim.cli._common import add_overwrite, add_quiet, args_record

HELP = "retarget both persons onto MuJoCo humanoids, track them with PD control, record contacts"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help="motion file (.npz): a pair, or an actor-only file (one humanoid)")
    p.add_argument("-o", "--output", required=True, help="SIM.npz to write (the input's keys plus the SIM keys)")
    p.add_argument("--stats", help="STATS.json to write: plausibility, tracking, contacts, stability")
    p.add_argument("--samples", action="store_true", help="track every reactor sample of the file")
    p.add_argument("--no-residual", action="store_true",
                   help="no residual pelvis wrench: pure PD tracking, falls are detected and reported")
    p.add_argument("--timestep", type=float, default=1.0 / 240.0, help="physics step [s] (default 1/240)")
    p.add_argument("--control-hz", type=float, default=60.0, help="control rate [1/s] (default 60)")
    p.add_argument("--kp-scale", type=float, default=1.0, help="factor on the joint PD stiffness (default 1)")
    p.add_argument("--damping-ratio", type=float, default=0.08,
                   help="joint PD damping kv = ratio * kp [s] (default 0.08)")
    p.add_argument("--no-inverse-dynamics", action="store_true", help="plain PD, no contact-aware feed-forward")
    p.add_argument("--threads", type=int, default=2, help="threads for --samples (default 2)")
    p.add_argument("--bvh-dir", help="also write the simulated motion as DIR/actor_sim.bvh and DIR/reactor_sim.bvh "
                   "(rotations from qpos, metres; opens in Blender with its default import settings)")
    p.add_argument("--bvh-up", choices=("y", "z"), default="y",
                   help="up axis of the BVH files (default y: Blender's default; z: the world frame unchanged)")
    add_overwrite(p)
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    import json

    from remos_sim.errors import InputError
    from remos_sim.fileio import check_output, write_text_atomic
    from remos_sim.motion.clip import load_pair, save_pair
    from remos_sim.physics.mjcf import HumanoidConfig
    from remos_sim.physics.simfile import sample_arrays, sim_arrays, track_stats
    from remos_sim.physics.tracker import TrackConfig, track

    check_output(args.output, overwrite=args.overwrite)
    if args.stats:
        check_output(args.stats, overwrite=args.overwrite)
    if args.threads < 1:
        raise InputError(f"--threads must be at least 1, got {args.threads}")
    clip = load_pair(args.input)
    if args.bvh_dir:
        from remos_sim.physics.bvh_export import sim_bvh_paths

        sim_bvh_paths(args.bvh_dir, 1 if clip.reactor is None and not args.samples else 2, overwrite=args.overwrite)
    cfg = TrackConfig(timestep=args.timestep, control_hz=args.control_hz, residual=not args.no_residual,
                      kp_scale=args.kp_scale, inverse_dynamics=not args.no_inverse_dynamics,
                      humanoid=HumanoidConfig(damping_ratio=args.damping_ratio))
    if args.samples:
        if clip.reactor_samples is None:
            raise InputError(f"{args.input}: --samples asked for, but the file has no reactor_samples")
        S = len(clip.reactor_samples)
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=args.threads) as ex:
            results = list(ex.map(lambda s: track(clip, cfg, sample=s), range(S)))
        result = results[0]
    else:
        results = None
        result = track(clip, cfg)
    extras = dict(clip.extras)
    extras.update(sim_arrays(result))
    stats = track_stats(result, clip.skeleton)
    if results is not None:
        extras.update(sample_arrays(results))
        stats["samples"] = [track_stats(r, clip.skeleton)["tracking"] for r in results]
    record = {k: v for k, v in args_record(args).items() if k != "verb"}
    out = clip.replace(extras=extras).with_record("track", **record, stable=result.unstable_frame < 0)
    save_pair(out, args.output, overwrite=args.overwrite)
    if args.stats:
        write_text_atomic(args.stats, json.dumps(stats, indent=2), overwrite=args.overwrite)
    if args.bvh_dir:
        from remos_sim.physics.bvh_export import write_sim_bvh

        write_sim_bvh(args.bvh_dir, result.scene_xml, list(result.qpos), skeleton=clip.skeleton, fps=clip.fps,
                      up=args.bvh_up, overwrite=args.overwrite)
    if not args.quiet:
        for who, t in stats["tracking"].items():
            print(f"{who}: tracking error {t['tracking_error_mm']['mean']:.1f} mm, residual force "
                  f"{t['residual_force_n']['mean']:.0f} N ({100 * t['residual_force_share_of_weight']['mean']:.1f} % "
                  f"of weight), tracked {100 * t['tracked_share']:.0f} % of frames, fall frame {t['fall_frame']}")
        if result.unstable_frame >= 0:
            print(f"warning: the simulation went unstable at frame {result.unstable_frame}; stopped there")
    return 0
