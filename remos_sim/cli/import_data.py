"""``remos-sim import FORMAT SRC -o DIR``: a data set folder into a folder of pair files.

Formats: ``remocap`` (LindyHop, Ninjutsu), ``interhuman``, ``expi``, ``joints`` (plain npz/npy arrays).
Writes ``DIR/<split>/<clip>.npz`` and ``DIR/dataset.json``; prints a summary (clips, frames, skipped
clips and why, bone-length constancy, the up axis found, the format's uncertain points).
"""

from __future__ import annotations

import argparse

from remos_sim.cli._common import add_overwrite, add_quiet, add_seed, args_record, progress

NAME = "import"
HELP = "import a data set folder (remocap, interhuman, expi, joints) as pair files DIR/<split>/<clip>.npz"

_FLOOR_HELP = ("none: keep the source's heights; shared: move both persons so the lowest ankle/toe joint "
               "of the clip is at z = 0; each: do so per person (default none)")  # fmt: skip


def _positive(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not 0 < x < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return x


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("src", metavar="SRC", help="the data set folder (or file, for 'joints')")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="the data set folder to write")
    p.add_argument("--floor", choices=("none", "shared", "each"), default="none", help=_FLOOR_HELP)
    p.add_argument("--split", metavar="TRAIN/VAL/TEST",
                   help="split by clip into train/val/test with these percentages, e.g. 80/10/10 (seeded by "
                        "--split-seed), instead of the source's own split or 'all'")  # fmt: skip
    p.add_argument("--split-seed", type=int, default=0, help="seed of the clip shuffle of --split (default 0)")
    add_overwrite(p)
    add_quiet(p)


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="format", metavar="FORMAT")
    sub.required = True

    r = sub.add_parser("remocap", help="ReMoCap LindyHop (seq_N/0,1/) or Ninjutsu (shot_NNN/0,1 files)",
                       description="ReMoCap: BVH (preferred) or world-position CSV, mm -> m, Y up -> Z up, "
                                   "69 joints (remocap69), folder 0 is the actor")  # fmt: skip
    _common(r)
    r.add_argument("--subset", choices=("lindyhop", "ninjutsu"), help="which subset, where SRC holds both")
    r.add_argument("--source", choices=("auto", "bvh", "csv"), default="auto",
                   help="read the BVH files (their own channel order) or the world-position CSVs; auto: BVH "
                        "where present (default auto)")  # fmt: skip
    r.add_argument("--fps", type=_positive, help="frame rate of the files (default: LindyHop 50, Ninjutsu 25)")

    h = sub.add_parser("interhuman", help="InterHuman motions_processed/person1|person2/*.npy (22 body joints)",
                       description="InterHuman: 22 SMPL body joints of the 492-dim rows, 30 fps, Z up; "
                                   "the split files train/val/test.txt and ignore_list.txt")  # fmt: skip
    _common(h)
    h.add_argument("--actor", choices=("random", "person1", "person2"), default="random",
                   help="which person is the actor: random per clip with --seed (the paper), or always one")
    add_seed(h)
    h.add_argument("--min-frames", type=int, default=15, help="skip shorter clips (InterGen: 15)")

    e = sub.add_parser("expi", help="ExPI acro1|acro2/<action><n>/mocap_cleaned.tsv (leader -> follower)",
                       description="ExPI: leader as actor, follower as reactor, mm -> m, Z up, 25 fps; NaN "
                                   "frames dropped and counted")  # fmt: skip
    _common(e)
    e.add_argument("--protocol", choices=("common", "unseen", "none"), default="common",
                   help="common: common actions, acro2 train / acro1 test (the paper); unseen: common actions "
                        "train, the others test; none: all clips in 'all' (default common)")  # fmt: skip
    e.add_argument("--joints", type=int, choices=(16, 18), default=16,
                   help="16: drop the lhead/rhead markers as the paper; 18: keep all (default 16)")

    j = sub.add_parser("joints", help="npz/npy files with two (N, J, 3) arrays and joint names",
                       description="plain joint arrays: a file, a folder of files (-> all/), or a folder of "
                                   "split folders; SMPL joint names map onto smplh22/smplh52")  # fmt: skip
    _common(j)
    j.add_argument("--actor-key", default="actor", help="npz key of the actor (default actor)")
    j.add_argument("--reactor-key", default="reactor", help="npz key of the reactor (default reactor)")
    j.add_argument("--names-key", default="joint_names", help="npz key of the joint names (default joint_names)")
    j.add_argument("--parents-key", default="parents", help="npz key of the parent indices (default parents)")
    j.add_argument("--names", help="comma-separated joint names, where the files have none")
    j.add_argument("--parents", help="comma-separated parent indices (-1 for the root), where the files have none")
    j.add_argument("--skeleton", help="a known skeleton name (e.g. smplh22, smplh52, remocap69)")
    j.add_argument("--units", choices=("m", "cm", "mm", "inch"), default="m", help="units of the arrays (default m)")
    j.add_argument("--up", choices=("z", "y"), default="z", help="up axis of the arrays (default z)")
    j.add_argument("--fps", type=_positive, help="frame rate (default: the files' 'fps' array)")
    j.add_argument("--body-only", action="store_true", help="mark the clips body-only (default: where no fingers)")


def _config(args: argparse.Namespace):
    from remos_sim.datasets import ExpiConfig, InterHumanConfig, JointsConfig, RemocapConfig
    from remos_sim.errors import InputError

    if args.format == "remocap":
        return RemocapConfig(subset=args.subset, source=args.source, fps=args.fps)
    if args.format == "interhuman":
        return InterHumanConfig(actor=args.actor, seed=args.seed, min_frames=args.min_frames)
    if args.format == "expi":
        return ExpiConfig(protocol=args.protocol, joints=args.joints)
    names = tuple(n.strip() for n in args.names.split(",")) if args.names else None
    try:
        parents = tuple(int(v) for v in args.parents.split(",")) if args.parents else None
    except ValueError:
        raise InputError(f"--parents must be comma-separated integers, got {args.parents!r}") from None
    return JointsConfig(
        actor_key=args.actor_key, reactor_key=args.reactor_key, names_key=args.names_key,
        parents_key=args.parents_key, names=names, parents=parents, skeleton=args.skeleton, units=args.units,
        up=args.up, fps=args.fps, body_only=True if args.body_only else None,
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    from remos_sim.datasets import SplitConfig, plan_import, run_import, split_plan

    split = SplitConfig.parse(args.split, seed=args.split_seed) if args.split else None
    plan = plan_import(args.format, args.src, _config(args))
    if split is not None:
        plan = split_plan(plan, split)
    summary = run_import(
        plan,
        args.output,
        overwrite=args.overwrite,
        floor=args.floor,
        record={"args": args_record(args)},
        progress=lambda tasks, total: progress(tasks, quiet=args.quiet, total=total, desc=f"import {args.format}"),
    )
    print(summary.text())
    print(f"splits: {plan.split_rule}" if plan.split_rule else "splits: none")
    return 0
