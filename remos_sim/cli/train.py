"""``remos-sim train``: train the body and hand stages of ReMoS on a data set folder; resumable."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from remos_sim.cli._common import add_quiet, add_seed, device

HELP = "train the body and hand stages on a data set folder (re-run the same command to resume)"

_ABLATIONS = ("none", "no-costxa", "no-reaction-loss", "no-cascade", "no-diffusion")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", required=True, help="data set folder with train/ (and val/) pair files")
    p.add_argument("-o", "--output", required=True, metavar="RUN_DIR",
                   help="run directory (checkpoints, log.jsonl); an existing run there is resumed")
    p.add_argument("--max-steps", type=int, default=None, help="total optimizer steps of the run")
    p.add_argument("--time-limit", default=None, help="stop (with a checkpoint) after this long: 3600, 90m, 1.5h")
    p.add_argument("--ablation", choices=_ABLATIONS, default="none", help="train an ablated variant (Sec. 5.2)")
    p.add_argument("--batch-size", type=int, default=32, help="windows per optimizer step (default 32)")
    p.add_argument("--lr", type=float, default=1e-3, help="Adam's base learning rate (default 1e-3)")
    p.add_argument("--window", type=int, default=20, help="frames per training window (default 20)")
    p.add_argument("--stride", type=int, default=5, help="frames between window starts (default 5)")
    p.add_argument("--d-model", type=int, default=64, help="width of the denoisers' attention blocks (default 64)")
    p.add_argument("--layers", type=int, default=2, help="attention blocks per denoiser (default 2)")
    p.add_argument("--heads", type=int, default=4, help="attention heads per block (default 4)")
    p.add_argument("--checkpoint-every", type=int, default=200, help="steps between checkpoints (default 200)")
    p.add_argument("--keep", type=int, default=3, help="checkpoints kept, the newest (default 3)")
    p.add_argument("--foot-after-epoch", type=float, default=1.0, help="epoch from which L_foot counts (default 1)")
    p.add_argument("--no-augment", action="store_true", help="no mirror / swap augmentation")
    p.add_argument("--no-swap", action="store_true",
                   help="no actor/reactor swap augmentation (not in the paper); mirroring stays")
    p.add_argument("--conditioning", choices=("add", "adaln"), default="add",
                   help="how the diffusion step enters each block: add (the paper: after the attention) or adaln "
                        "(adaptive layer norm before every attention, zero-initialized; default add)")
    p.add_argument("--positions", choices=("input", "rope"), default="input",
                   help="input (the paper: at the input only) or rope (also rotary frame positions and joint "
                        "embeddings on every attention's queries and keys; default input)")
    p.add_argument("--context", type=int, default=0, metavar="FRAMES",
                   help="frames of the actor on each side of a window that the body stage also sees (0: the "
                        "window alone, the paper; 40 at 20 fps: 5 s in all)")
    p.add_argument("--context-stride", type=int, default=4, metavar="K",
                   help="one context frame every K frames (default 4)")
    p.add_argument("--lr-schedule", choices=("step", "cosine"), default="step",
                   help="step (the paper's StepLR x0.99 every 5 epochs) or cosine (to 0.1 x lr over --max-steps, "
                        "which it needs; default step)")
    p.add_argument("--warmup-steps", type=int, default=0, help="linear LR warm-up steps of the cosine schedule")
    p.add_argument("--bf16", action="store_true", help="bfloat16 autocast of the forward passes")
    p.add_argument("--ema-decay", type=float, default=0.999, metavar="D",
                   help="decay of the weight EMA the exported model ships (0: none; default 0.999)")
    p.add_argument("--zero-snr", action="store_true",
                   help="noise schedule rescaled to zero terminal SNR (Lin et al. 2024; not in the paper)")
    p.add_argument("--paper-normalization", action="store_true",
                   help="Sec. 5.1's translation only: do not turn each window to the actor's facing")
    p.add_argument("--window-frame", action="store_true",
                   help="translate each window by the actor's root at its first frame, not at every frame "
                        "(the actor's trajectory stays visible; not in the paper)")
    p.add_argument("--init-from", metavar="CHECKPOINT", default=None,
                   help="start a new run from this checkpoint's weights (fine-tuning; same network sizes; a run with "
                   "--context may start from one without: its context input starts fresh)")
    p.add_argument("--device", type=device, default="cpu",
                   help="torch device: cpu, cuda, cuda:N or mps, checked before any work (default cpu)")
    p.add_argument("--nproc", type=int, default=1,
                   help="data-parallel processes on this machine (gloo on the CPU, NCCL on GPUs); the batch is split")
    p.add_argument("--threads", type=int, default=None,
                   help="torch CPU threads per process (default: torch's choice)")
    add_seed(p)
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    from remos_sim.train.trainer import TrainConfig, parse_duration, train

    if args.threads is not None:
        import torch

        torch.set_num_threads(max(1, args.threads))
    config = TrainConfig(
        window=args.window, stride=args.stride, d_model=args.d_model, layers=args.layers, heads=args.heads,
        ablation=None if args.ablation == "none" else args.ablation, batch_size=args.batch_size, lr=args.lr,
        foot_after_epoch=args.foot_after_epoch, mirror=not args.no_augment,
        swap=not (args.no_augment or args.no_swap), conditioning=args.conditioning, positions=args.positions,
        context=args.context, context_stride=args.context_stride, lr_schedule=args.lr_schedule,
        warmup_steps=args.warmup_steps,
        seed=args.seed, bf16=args.bf16, max_steps=args.max_steps,
        time_limit=None if args.time_limit is None else parse_duration(args.time_limit),
        checkpoint_every=args.checkpoint_every, keep=args.keep, zero_snr=args.zero_snr, ema_decay=args.ema_decay,
        face_actor=not args.paper_normalization, window_frame=args.window_frame and not args.paper_normalization,
        init_from=None if args.init_from is None else str(Path(args.init_from).resolve()),
    )
    bar = None
    if not args.quiet and sys.stdout.isatty():
        from tqdm import tqdm

        bar = tqdm(total=args.max_steps, desc="train", dynamic_ncols=True, leave=False)

    def on_step(step: int, rec: dict) -> None:
        if bar is not None:
            bar.n = step
            post = {k: f"{v:.4g}" for k, v in rec.items() if k in ("loss", "body/loss", "hands/loss", "joint/loss")}
            bar.set_postfix(post, refresh=False)
            bar.refresh()

    command = "remos-sim " + " ".join(sys.argv[1:]) if sys.argv and "remos" in sys.argv[0] else None
    from remos_sim.distributed import ddp

    if args.nproc > 1:  # N local processes; rank 0 writes the run folder (see remos_sim.distributed.ddp)
        from remos_sim.errors import InputError
        from remos_sim.motion.dataset import list_split

        list_split(args.data, "train")  # bad input is reported here, not from inside a worker
        if config.batch_size % args.nproc:
            raise InputError(f"--batch-size {config.batch_size} must be a multiple of --nproc {args.nproc}")
        ddp.spawn(_train_worker, (config, args.data, args.output, command, args.device, args.threads),
                  config=ddp.DistConfig(nproc=args.nproc))
        print(f"trained with {args.nproc} processes; run folder {args.output}")
        return 0
    if ddp.under_torchrun():
        ddp.init_from_env()
    try:
        res = train(config, args.data, args.output, on_step=on_step, command=command, device=args.device)
    finally:
        if bar is not None:
            bar.close()
    loss = res.last.get("loss")
    print(f"trained steps {res.start_step}..{res.step} in {res.seconds:.0f} s (stopped by {res.stopped_by}); "
          f"last loss {loss if loss is None else f'{loss:.4g}'}; checkpoint {res.checkpoint}")
    return 0


def _train_worker(config, data: str, output: str, command: str | None, device: str, threads: int | None) -> None:
    """One data-parallel rank (module level, so torch.multiprocessing can pickle it)."""
    import torch

    from remos_sim.distributed import ddp
    from remos_sim.train.trainer import train

    if threads is not None:
        torch.set_num_threads(max(1, threads))
    if device.startswith("cuda"):
        device = f"cuda:{ddp.rank()}"
        torch.cuda.set_device(device)
    train(config, data, output, command=command, device=device)
