"""remos-sim track: retarget both persons onto MuJoCo humanoids, track them with PD control, record contacts.

A thin layer over :func:`remos_sim.physics.simfile.track_to_sim` (one file) and
:func:`remos_sim.distributed.ray_jobs.track_folder_command` (a folder, serially or on Ray).
"""

from __future__ import annotations

import argparse

from remos_sim.cli._common import add_overwrite, add_quiet, args_record, device

HELP = "retarget both persons onto MuJoCo humanoids, track them with PD control, record contacts"

# Flags that choose where and how the work runs, not what it computes: left out of the provenance
# record, so that a folder tracked with and without --ray gives the same files.
_RUN_ONLY = ("verb", "overwrite", "quiet", "workers", "ray", "address")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help="motion file (.npz): a pair, or an actor-only file (one humanoid); or a folder of "
                   "them (then -o is a folder: OUT_DIR/<name>/SIM.npz and OUT_DIR/<name>/STATS.json per file)")
    p.add_argument("-o", "--output", required=True, help="SIM.npz to write (the input's keys plus the SIM keys), "
                   "or the output folder where INPUT is a folder")
    p.add_argument("--stats", metavar="STATS.json",
                   help="stats file to write: plausibility, tracking, contacts, stability (one file; default: none)")
    p.add_argument("--all-samples", dest="samples", action="store_true",
                   help="track every reactor sample of the file (each gets its full entry in STATS.json's samples)")
    p.add_argument("--no-residual", action="store_true",
                   help="no residual pelvis wrench: pure PD tracking, falls are detected and reported")
    p.add_argument("--timestep", type=float, default=1.0 / 240.0, help="physics step [s] (default 1/240)")
    p.add_argument("--control-hz", type=float, default=60.0, help="control rate [1/s] (default 60)")
    p.add_argument("--kp-scale", type=float, default=1.0, help="factor on the joint PD stiffness (default 1)")
    p.add_argument("--damping-ratio", type=float, default=0.08,
                   help="joint PD damping kv = ratio * kp [s] (default 0.08)")
    p.add_argument("--no-inverse-dynamics", action="store_true", help="plain PD, no contact-aware feed-forward")
    p.add_argument("--touch", choices=("planned", "predicted", "none"), default=None,
                   help="planned: where the clip plans contacts (meta contacts), retarget both persons contact-aware, "
                   "closing a hand the kinematics leaves short onto the partner; predicted: the same onto the touch "
                   "predictor's plan for the actor (what `remos-sim sample --touch predicted` seeks; one file); none: "
                   "plain retargeting. Default on the mujoco backend: the plan the clip's reaction was sampled with "
                   "(predicted where its last sample record says so, else planned); on mjwarp, which has no "
                   "contact-aware retargeting: none")
    p.add_argument("--workers", type=int, default=2, help="worker processes for --all-samples (default 2)")
    p.add_argument("--backend", choices=("mujoco", "mjwarp"), default="mujoco",
                   help="simulator: mujoco (MuJoCo C, default) or mjwarp (MuJoCo Warp: all clips or samples as the "
                   "worlds of one batch, on a GPU where there is one; plain PD + residual, no inverse dynamics)")
    p.add_argument("--device", type=device, default=None,
                   help="Warp device for --backend mjwarp (cuda:N or cpu, checked before any work; default: a GPU "
                        "if any)")
    p.add_argument("--ray", action="store_true", help="with a folder input: one Ray task per file")
    p.add_argument("--address", help="with --ray: the Ray cluster to join (auto, HOST:6379, ray://HOST:10001); "
                   "default: start a local instance")
    p.add_argument("--bvh-dir", help="also write the simulated motion as DIR/actor_sim.bvh and DIR/reactor_sim.bvh "
                   "(rotations from qpos, metres; opens in Blender with its default import settings)")
    p.add_argument("--bvh-up", choices=("y", "z"), default="y",
                   help="up axis of the BVH files (default y: Blender's default; z: the world frame unchanged)")
    add_overwrite(p)
    add_quiet(p)


def _check_flags(args: argparse.Namespace, folder: bool) -> None:
    from pathlib import Path

    from remos_sim.errors import InputError

    if args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    if args.address is not None and not args.ray:
        raise InputError("--address names the Ray cluster of --ray; add --ray or leave --address out")
    if args.touch in ("planned", "predicted") and args.backend == "mjwarp":
        raise InputError(f"--touch {args.touch} (contact-aware retargeting) runs on --backend mujoco; use --touch none")
    if args.touch == "predicted" and folder:
        raise InputError("--touch predicted tracks one file; a folder run takes --touch planned or none")
    if args.device is not None and args.backend != "mjwarp":
        raise InputError("--device chooses the Warp device of --backend mjwarp; add --backend mjwarp or leave it out")
    if folder:
        wrong = [f for f, on in (("--stats", args.stats), ("--all-samples", args.samples),
                                 ("--bvh-dir", args.bvh_dir)) if on]
        if wrong:
            raise InputError(f"{args.input} is a folder: {', '.join(wrong)} apply to a single file (a folder run "
                             "writes OUT_DIR/<name>/SIM.npz and OUT_DIR/<name>/STATS.json per file)")
        if Path(args.output).suffix.lower() == ".npz":
            raise InputError(f"{args.input} is a folder, so -o names the output folder, but {args.output} looks "
                             "like a file; give a folder (e.g. -o sims/)")
    elif args.ray:
        raise InputError(f"--ray tracks a folder of pair files; {args.input} is not a folder")


def sampled_touch(clip) -> str:
    """The touch source a clip's reactions were sampled with: ``predicted`` where its last ``sample`` record
    sought the touch predictor's plan, else ``planned`` (the clip's own planned contacts, where it has any)."""
    sampled = [r for r in clip.meta.get("history", []) if r.get("verb") == "sample"]
    return "predicted" if sampled and sampled[-1].get("touch") == "predicted" else "planned"


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from remos_sim.fileio import check_output, write_text_atomic
    from remos_sim.physics.mjcf import HumanoidConfig
    from remos_sim.physics.tracker import TrackConfig

    folder = Path(args.input).is_dir()
    _check_flags(args, folder)
    clip = None
    if not folder:
        from remos_sim.motion.clip import load_pair

        clip = load_pair(args.input)
    if args.touch is None:  # recorded as used
        args.touch = "none" if args.backend != "mujoco" else "planned" if clip is None else sampled_touch(clip)
    touch = "planned" if args.touch == "predicted" else args.touch  # the config's mode; the plan is passed
    cfg = TrackConfig(timestep=args.timestep, control_hz=args.control_hz, residual=not args.no_residual,
                      kp_scale=args.kp_scale, inverse_dynamics=not args.no_inverse_dynamics, touch=touch,
                      humanoid=HumanoidConfig(damping_ratio=args.damping_ratio))
    record = {k: v for k, v in args_record(args).items() if k not in _RUN_ONLY}
    if folder:
        from remos_sim.distributed.ray_jobs import track_folder_command

        record.pop("backend", None)  # the folder run records the backend itself
        record.pop("output", None)  # (so two output folders of one input hold the same files)
        return track_folder_command(args.input, args.output, config=cfg, use_ray=args.ray, address=args.address,
                                    backend=args.backend, device=args.device, overwrite=args.overwrite,
                                    quiet=args.quiet, record=record)

    from remos_sim.motion.clip import save_pair
    from remos_sim.physics.simfile import track_to_sim

    check_output(args.output, overwrite=args.overwrite)
    if args.stats:
        check_output(args.stats, overwrite=args.overwrite)
    plan = None
    if args.touch == "predicted":
        from remos_sim.sampling import touch_plan

        plan = touch_plan(clip, "predicted")
    if args.bvh_dir:
        from remos_sim.physics.bvh_export import sim_bvh_paths

        sim_bvh_paths(args.bvh_dir, 1 if clip.reactor is None and not args.samples else 2, overwrite=args.overwrite)
    out, stats = track_to_sim(clip, cfg, samples=args.samples, workers=args.workers, backend=args.backend,
                              device=args.device, record=record, touch=plan)
    save_pair(out, args.output, overwrite=args.overwrite)
    if args.stats:
        write_text_atomic(args.stats, json.dumps(stats, indent=2), overwrite=args.overwrite)
    if args.bvh_dir:
        from remos_sim.physics.bvh_export import write_sim_bvh

        qpos = [out.extras[f"{who}_qpos"] for who in ("actor", "reactor") if f"{who}_qpos" in out.extras]
        write_sim_bvh(args.bvh_dir, str(out.extras["scene_mjcf"]), qpos, skeleton=clip.skeleton, fps=clip.fps,
                      up=args.bvh_up, overwrite=args.overwrite)
    if not args.quiet:
        for who, t in stats["tracking"].items():
            print(f"{who}: tracking error {t['tracking_error_mm']['mean']:.1f} mm, residual force "
                  f"{t['residual_force_n']['mean']:.0f} N ({100 * t['residual_force_share_of_weight']['mean']:.1f} % "
                  f"of weight), tracked {100 * t['tracked_share']:.0f} % of frames, fall frame {t['fall_frame']}")
        print(f"wrote {args.output}" + (f" and {args.stats}" if args.stats else "")
              + (f" and {args.bvh_dir}/" if args.bvh_dir else ""))
        if not stats["stability"]["stable"]:
            print(f"warning: the simulation went unstable at frame {stats['stability']['unstable_frame']}; "
                  "stopped there")
    return 0
