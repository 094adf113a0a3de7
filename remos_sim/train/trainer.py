"""The ReMoS trainer (Sec. 3.3, App. A): both stages, Adam with a step or cosine LR schedule, resumable runs.

Body and hand stages are trained separately as in the paper: each has its own loss (Eq. 8 on its own
joints), its own diffusion step t and noise, and the hand stage is conditioned on the ground-truth
reactor body (teacher forcing; at sampling it gets the generated body). They share one Adam with one
parameter group per stage: Adam is per-parameter and the stages share no parameter, so this is
exactly two optimizers stepped together; gradient clipping is per group too.

Every step is a pure function of (seed, step) and the restored state: the batch order and the
augmentation come from :class:`~remos_sim.train.data.WindowData`, and the torch RNG (noise, t,
dropout) is reseeded from (seed, step) before each step. A run killed and re-run with the same
command continues from its last checkpoint and ends with the weights of an uninterrupted run.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import re
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from remos_sim.errors import InputError
from remos_sim.fileio import write_text_atomic
from remos_sim.motion.dataset import load_split
from remos_sim.train.data import Batch, WindowData, _seed, standardization
from remos_sim.train.ema import WeightEMA
from remos_sim.train.losses import LossWeights, stage_losses
from remos_sim.train.state import last_checkpoint, load_state, save_state

ABLATIONS = ("no-costxa", "no-reaction-loss", "no-cascade", "no-diffusion")
LR_SCHEDULES = ("step", "cosine")


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """Everything a training run is made of (the run directory stores it as JSON).

    Attributes:
      window, stride: frames per training window and the step between window starts.
      d_model, layers, heads, ff_mult, dropout, encoder_layers: the size of each stage's denoiser.
      conditioning, positions: how the step and the positions enter each stage (nn.config.DenoiserConfig;
        the paper: ``add`` and ``input``).
      context, context_stride: frames of the actor around each window the body stage sees, one every
        `context_stride` frames (nn.context; the paper: 0).
      mask_threshold: [m] of the hand-interaction masks (Eq. 4).
      zero_snr: the noise schedule rescaled to zero terminal SNR (diffusion.schedule; not in the paper).
      init_from: a checkpoint (same architecture, or one module fewer: a run with ``context`` from one without)
        whose weights start a new run (fine-tuning); None: random.
      face_actor: turn each window so the actor faces +X before the translation of Sec. 5.1 (see
        motion.normalize; False: the paper's normalization).
      window_frame: translate each window by the actor's root at its first frame, not at every frame
        (motion.normalize; False: the paper's per-frame translation).
      ablation: None or one of ABLATIONS (flags of the same model and loss, never a copy).
      batch_size, lr: Adam's batch and base learning rate (the paper: 64 and 1e-5 over 64K iterations; 1e-3
        suits the few thousand steps a CPU affords).
      lr_schedule: ``step`` (the paper's StepLR) or ``cosine`` (from `lr` down to `lr * lr_min_ratio` over
        `max_steps`, which it needs, after `warmup_steps` of linear warm-up; not in the paper).
      lr_step_epochs, lr_gamma: StepLR: multiply the LR by `lr_gamma` every `lr_step_epochs` epochs
        (the paper: 5 epochs, 0.99).
      warmup_steps, lr_min_ratio: of the cosine schedule.
      grad_clip: per-stage gradient norm clip (0: none).
      foot_after_epoch: epoch from which L_foot counts (the paper: 100 epochs of a much longer run).
      weights: the loss weights of Eq. 8 and Eq. 10 (the paper's by default).
      mirror, swap: augmentation by left/right mirroring and actor/reactor swap.
      seed: fixes initialization, batch order, augmentation, noise and dropout.
      bf16: bfloat16 autocast of the forward passes (CPU or GPU).
      max_steps: total optimizer steps of the run (None: until `time_limit`).
      time_limit: [s] wall time of this invocation after which it checkpoints and stops (None: none).
      checkpoint_every: steps between checkpoints; keep: checkpoints kept.
      val_windows: validation windows evaluated at each checkpoint (0: none).
      ema_decay: decay of the weight EMA kept beside the weights (train.ema; checkpoints hold it as
        ``ema.safetensors``, exports ship it); 0: none. It leaves the training itself unchanged.
    """

    window: int = 20
    stride: int = 5
    d_model: int = 64
    layers: int = 2
    heads: int = 4
    ff_mult: int = 2
    dropout: float = 0.0
    encoder_layers: int = 1
    conditioning: str = "add"
    positions: str = "input"
    context: int = 0
    context_stride: int = 4
    mask_threshold: float = 0.25
    face_actor: bool = True
    window_frame: bool = False
    zero_snr: bool = False
    init_from: str | None = None
    ablation: str | None = None
    batch_size: int = 32
    lr: float = 1e-3
    lr_schedule: str = "step"
    lr_step_epochs: float = 5.0
    lr_gamma: float = 0.99
    warmup_steps: int = 0
    lr_min_ratio: float = 0.1
    grad_clip: float = 1.0
    foot_after_epoch: float = 1.0
    weights: LossWeights = dataclasses.field(default_factory=LossWeights)
    mirror: bool = True
    swap: bool = True
    seed: int = 0
    bf16: bool = False
    max_steps: int | None = None
    time_limit: float | None = None
    checkpoint_every: int = 200
    keep: int = 3
    val_windows: int = 256
    ema_decay: float = 0.999

    def __post_init__(self) -> None:
        if self.ablation is not None and self.ablation not in ABLATIONS:
            raise InputError(f"ablation must be one of {', '.join(ABLATIONS)}, got {self.ablation!r}")
        for name in ("window", "stride", "batch_size", "checkpoint_every", "keep"):
            if getattr(self, name) < 1:
                raise InputError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.max_steps is not None and self.max_steps < 0:
            raise InputError(f"max_steps must be >= 0, got {self.max_steps}")
        if self.max_steps is None and self.time_limit is None:
            raise InputError("give max_steps or time_limit (or both) so the run ends")
        if not self.lr > 0:
            raise InputError(f"lr must be positive, got {self.lr}")
        if not 0.0 <= self.ema_decay < 1.0:
            raise InputError(f"ema_decay must be in [0, 1), got {self.ema_decay}")
        from remos_sim.nn.config import CONDITIONINGS, POSITIONS

        if self.conditioning not in CONDITIONINGS or self.positions not in POSITIONS:
            raise InputError(f"conditioning must be one of {CONDITIONINGS} and positions one of {POSITIONS}, got "
                             f"{self.conditioning!r} and {self.positions!r}")
        if self.context < 0 or self.context_stride < 1 or (self.context and self.context < self.context_stride):
            raise InputError(f"context must be 0 or at least context_stride (>= 1) frames, got {self.context} and "
                             f"{self.context_stride}")
        if self.lr_schedule not in LR_SCHEDULES:
            raise InputError(f"lr_schedule must be one of {', '.join(LR_SCHEDULES)}, got {self.lr_schedule!r}")
        if self.lr_schedule == "cosine" and not self.max_steps:
            raise InputError("the cosine LR schedule decays over max_steps: give max_steps (--max-steps)")
        if self.warmup_steps < 0 or not 0.0 <= self.lr_min_ratio <= 1.0:
            raise InputError(f"warmup_steps must be >= 0 and lr_min_ratio in [0, 1], got {self.warmup_steps} "
                             f"and {self.lr_min_ratio}")

    # What must not change when a run is resumed (the length limits may, except the cosine's horizon).
    def identity(self) -> dict:
        d = self.to_dict()
        for k in ("time_limit", "checkpoint_every", "keep", "ema_decay"):
            d.pop(k)
        if self.lr_schedule != "cosine":
            d.pop("max_steps")
        return d

    def lr_factor(self, step: int) -> float:
        """The cosine schedule's LR / `lr` after `step` optimizer steps: a linear warm-up over `warmup_steps`,
        then 0.5 (1 + cos(pi p)) from 1 down to `lr_min_ratio` as p goes from 0 to 1 at `max_steps`."""
        if step < self.warmup_steps:
            return (step + 1) / self.warmup_steps
        p = min(1.0, (step - self.warmup_steps) / max(1, self.max_steps - self.warmup_steps))
        return self.lr_min_ratio + (1.0 - self.lr_min_ratio) * 0.5 * (1.0 + math.cos(math.pi * p))

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        d = dict(d)
        d["weights"] = LossWeights(**d.get("weights", {}))
        d.setdefault("face_actor", False)  # runs started before the options
        d.setdefault("zero_snr", False)
        d.setdefault("window_frame", False)
        d.setdefault("ema_decay", 0.0)  # runs started before the weight EMA keep none
        d.setdefault("init_from", None)
        return cls(**d)  # options added later have their defaults (today's behaviour)

    def model_config(self, skeleton):
        """The ModelConfig of this run for `skeleton`, with the ablation applied."""
        from remos_sim.nn.config import DenoiserConfig, ModelConfig

        stage = dict(d_model=self.d_model, layers=self.layers, heads=self.heads, ff_mult=self.ff_mult,
                     dropout=self.dropout, encoder_layers=self.encoder_layers, conditioning=self.conditioning,
                     positions=self.positions)
        body = DenoiserConfig(**stage, attention="spatial-temporal" if self.ablation == "no-costxa" else "costxa")
        return ModelConfig.for_skeleton(
            skeleton, window=self.window, body=body, hands=DenoiserConfig(**stage),
            cascade=self.ablation != "no-cascade", diffusion=self.ablation != "no-diffusion",
            mask_threshold=self.mask_threshold, face_actor=self.face_actor, window_frame=self.window_frame,
            zero_snr=self.zero_snr, context=self.context, context_stride=self.context_stride,
        )

    @property
    def loss_weights(self) -> LossWeights:
        if self.ablation == "no-reaction-loss":
            return dataclasses.replace(self.weights, r=0.0)
        return self.weights


def make_lr_scheduler(opt: torch.optim.Optimizer, config: TrainConfig, steps_per_epoch: int):
    """The run's LR scheduler, stepped once per optimizer step (see TrainConfig.lr_schedule)."""
    if config.lr_schedule == "cosine":
        return torch.optim.lr_scheduler.LambdaLR(opt, lambda step: config.lr_factor(step))
    return torch.optim.lr_scheduler.StepLR(opt, step_size=max(1, round(config.lr_step_epochs * steps_per_epoch)),
                                           gamma=config.lr_gamma)


def parse_duration(text: str) -> float:
    """Seconds from ``3600``, ``90s``, ``90m``, ``1.5h``."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*([smh]?)\s*", str(text))
    if not m:
        raise InputError(f"a duration must look like 3600, 90s, 90m or 1.5h; got {text!r}")
    return float(m.group(1)) * {"": 1, "s": 1, "m": 60, "h": 3600}[m.group(2)]


@dataclasses.dataclass(frozen=True)
class TrainResult:
    """What a call of :func:`train` did."""

    run_dir: Path
    start_step: int
    step: int
    seconds: float
    stopped_by: str  # "max_steps" or "time_limit"
    checkpoint: Path | None
    last: dict


class _Stepper:
    """The loss of one training step for a model, its schedule and the data."""

    def __init__(self, model, schedule, cfg: TrainConfig, train_hands: bool) -> None:
        self.model, self.schedule, self.cfg = model, schedule, cfg
        self.skel = model.skeleton
        self.train_hands = train_hands
        self.weights = cfg.loss_weights
        self.rows = (0, 0)  # this rank's [a, b) rows of the global batch; (0, 0): one process
        self.global_batch = cfg.batch_size

    def _noisy(self, z0: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(z_t, t) of Eq. 1 for clean z0 (B, N, K, 3), t uniform in [0, T); zeros and t = 0 without diffusion.

        Under data parallelism t and the noise are drawn for the global batch (every rank draws the same,
        its RNG seeded from (seed, step)) and sliced to this rank's rows, so N processes match one.
        """
        B = z0.shape[0]
        if not self.model.config.diffusion:
            return torch.zeros_like(z0), torch.zeros(B, dtype=torch.long, device=z0.device)
        a, b = self.rows
        B_all = B if b - a == 0 else self.global_batch
        t = torch.randint(0, self.model.config.T, (B_all,), device=z0.device)
        noise = torch.randn((B_all, *z0.shape[1:]), device=z0.device, dtype=z0.dtype)
        if B_all != B:
            t, noise = t[a:b], noise[a:b]
        return self.schedule.q_sample(z0, t, noise), t

    def _autocast(self):
        if self.cfg.bf16:
            return torch.autocast(device_type=self.model.mean.device.type, dtype=torch.bfloat16)
        return contextlib.nullcontext()

    def losses(self, b: Batch, *, foot_on: bool) -> dict[str, torch.Tensor]:
        m, sk = self.model, self.skel
        z = m.standardize(b.reactor_n)
        za = m.standardize(b.actor_n)
        out: dict[str, torch.Tensor] = {}
        common = dict(weights=self.weights, foot_on=foot_on)
        zc = None if b.context_n is None else m.standardize(b.context_n)  # (B, C, J, 3)
        if not m.config.cascade:
            z_t, t = self._noisy(z)
            with self._autocast():
                pred = m.denoise_joint(z_t, t, za, context=None if zc is None else (zc, b.context_inside))
            pred_n = m.destandardize(pred.float())
            ls = stage_losses(pred_n, b.reactor_n, b.actor_n, b.root_w, sk, np.arange(sk.num_joints), **common)
            out.update({f"joint/{k}": v for k, v in ls.items()})
            out["loss"] = ls["loss"]
            return out
        bi, hi = sk.body_indices, sk.hand_indices
        z_t, t = self._noisy(z[..., bi, :])
        with self._autocast():
            pred = m.denoise_body(z_t, t, za[..., bi, :],
                                  context=None if zc is None else (zc[..., bi, :], b.context_inside))
        pred_n = b.reactor_n.clone()
        pred_n[..., bi, :] = m.destandardize(pred.float(), "body")
        ls = stage_losses(pred_n, b.reactor_n, b.actor_n, b.root_w, sk, bi, **common)
        out.update({f"body/{k}": v for k, v in ls.items()})
        total = ls["loss"]
        if self.train_hands:
            mask_a, mask_r = m.masks(b.actor_n, b.reactor_n)
            z_t, t = self._noisy(z[..., hi, :])
            with self._autocast():
                pred = m.denoise_hands(z_t, t, za[..., hi, :], z[..., bi, :], mask_a, mask_r)
            pred_n = b.reactor_n.clone()
            pred_n[..., hi, :] = m.destandardize(pred.float(), "hands")
            lh = stage_losses(pred_n, b.reactor_n, b.actor_n, b.root_w, sk, hi, **common)
            out.update({f"hands/{k}": v for k, v in lh.items()})
            total = total + lh["loss"]
        out["loss"] = total
        return out


def _to(b: Batch, device: str) -> Batch:
    return b if device == "cpu" else b.to(device)


_CONTEXT_INPUT = ("in_context", "context_outside")  # the modules of --context (nn.denoiser), all a run may add


def _init_from(model, path: str) -> list[str]:
    """Copies the weights (and standardization buffers) of the checkpoint at `path` into `model`. A module
    that this run adds and the checkpoint lacks (the actor context's input of ``--context``) keeps its own
    initialization; every weight of the checkpoint must fit one of the run's. Returns the names kept."""
    from remos_sim.nn.checkpoint import load_model

    src, _ = load_model(path)
    want, have = model.state_dict(), src.state_dict()
    fresh = sorted(set(want) - set(have))
    bad = sorted(k for k in have if k not in want or want[k].shape != have[k].shape)
    bad += [k for k in fresh if not set(k.split(".")) & set(_CONTEXT_INPUT)]
    if bad:
        raise InputError(f"--init-from {path}: its network differs from this run's (e.g. {bad[:3]}); use the same "
                         "sizes, skeleton and ablation")
    model.load_state_dict(have, strict=False)
    return fresh


def _any_rank(flag: bool, distributed: bool) -> bool:
    """`flag` of any rank (every rank must stop at the same step)."""
    if not distributed:
        return flag
    import torch.distributed as dist

    t = torch.tensor([1 if flag else 0])
    dist.all_reduce(t, op=dist.ReduceOp.MAX)
    return bool(t.item())


def _param_groups(model) -> list[dict]:
    groups = []
    for name in ("body", "hands", "joint"):
        stage = getattr(model, name, None)
        if stage is not None:
            groups.append({"params": list(stage.parameters()), "name": name})
    seen = {id(p) for g in groups for p in g["params"]}
    rest = [p for p in model.parameters() if id(p) not in seen]
    if rest:
        groups.append({"params": rest, "name": "other"})
    return groups


def _truncate_log(path: Path, step: int) -> None:
    """Drops log lines past `step` (steps a killed run did after its last checkpoint)."""
    if not path.is_file():
        return
    keep = [ln for ln in path.read_text().splitlines() if ln.strip() and json.loads(ln).get("step", 0) <= step]
    write_text_atomic(path, "".join(ln + "\n" for ln in keep), overwrite=True)


def _val_batch(val: WindowData | None, n: int, seed: int) -> Batch | None:
    if val is None or n == 0:
        return None
    b = val.all_normalized()
    g = torch.Generator().manual_seed(_seed(seed, 4))
    idx = torch.randperm(len(val), generator=g)[:n]
    return b.select(idx)


def train(
    config: TrainConfig,
    data_dir: str | os.PathLike,
    run_dir: str | os.PathLike,
    *,
    on_step: Callable[[int, dict], None] | None = None,
    command: str | None = None,
    device: str = "cpu",
) -> TrainResult:
    """Trains (or resumes) a run.

    Args:
      config: the run's configuration; a resumed run must have the same, except the length limits.
      data_dir: a data set folder with ``train/`` (and optionally ``val/``) pair files.
      run_dir: the run directory (created; resumed from ``last.json`` where it has one).
      on_step: called after every step with (step, log record), e.g. for a progress bar.
      command: the command line, recorded in the run's config and checkpoints.
      device: torch device to train on (``cpu``, ``cuda``); results agree across devices only to rounding.

    Raises:
      InputError: bad data or a run directory that holds another configuration.
    """
    from remos_sim.diffusion.schedule import NoiseSchedule
    from remos_sim.nn.cascade import build_model
    from remos_sim.nn.config import ModelConfig

    t_start = time.monotonic()
    run = Path(run_dir)
    train_clips = load_split(data_dir, "train")
    skel = train_clips[0].skeleton
    try:
        val_clips = load_split(data_dir, "val")
    except InputError:
        val_clips = []
    views = dict(face=config.face_actor, window_frame=config.window_frame, context=config.context,
                 context_stride=config.context_stride)
    data = WindowData(train_clips, window=config.window, stride=config.stride, mirror=config.mirror,
                      swap=config.swap, **views)
    val = WindowData(val_clips, window=config.window, stride=config.window, mirror=False, swap=False, **views) \
        if val_clips else None
    train_hands = skel.has_hands and not all(c.body_only for c in train_clips)

    mcfg = config.model_config(skel)
    torch.manual_seed(config.seed)
    model = build_model(mcfg)
    mean, std = standardization(data)
    model.set_standardization(mean, std)
    if config.init_from is not None:  # fine-tuning: its weights and standardization (resuming overrides them)
        _init_from(model, config.init_from)
    model.to(device)
    # data parallelism (remos_sim.distributed.ddp): every rank builds the same model from the seed, computes
    # its rows of the global batch, DDP averages the gradients; only rank 0 writes.
    from remos_sim.distributed import ddp

    distributed = ddp.is_initialized() and ddp.world_size() > 1
    main = ddp.is_main()
    wrapped = ddp.wrap(model)
    model = ddp.unwrap(wrapped)
    schedule = NoiseSchedule.from_config(mcfg)
    groups = _param_groups(model)
    opt = torch.optim.Adam(groups, lr=config.lr)
    spe = data.steps_per_epoch(config.batch_size)
    sched = make_lr_scheduler(opt, config, spe)

    run_cfg = {"train": config.to_dict(), "model": mcfg.to_dict(), "data": str(Path(data_dir).resolve()),
               "train_windows": len(data), "steps_per_epoch": spe, "train_hands": train_hands,
               "command": command}
    ema = WeightEMA(model, config.ema_decay) if config.ema_decay > 0 else None
    cfg_path = run / "train_config.json"
    ck = last_checkpoint(run) if run.is_dir() else None
    step = 0
    if ck is not None:
        old = json.loads(cfg_path.read_text()) if cfg_path.is_file() else {}
        old_train = TrainConfig.from_dict(old["train"]).identity() if "train" in old else None
        # compared through the dataclasses, so a run written before a new option (at its default) resumes
        old_model = ModelConfig.from_dict(old["model"]).to_dict() if "model" in old else None
        if old_train != config.identity() or old_model != mcfg.to_dict():
            raise InputError(f"{run} holds a run with another configuration; resume it with the same options "
                             f"or choose another -o folder")
        step = load_state(ck, model=model, optimizer=opt, scheduler=sched, ema=ema)  # every rank: the same files
        if main:
            _truncate_log(run / "log.jsonl", step)
    elif run.is_dir() and any(run.iterdir()) and main:
        # a run killed before its first checkpoint starts again; anything else is not ours to overwrite
        names = {p.name for p in run.iterdir()}
        old = json.loads(cfg_path.read_text()) if cfg_path.is_file() else {}
        same = "train" in old and TrainConfig.from_dict(old["train"]).identity() == config.identity()
        if not (names <= {"train_config.json", "log.jsonl", "checkpoints"} and same):
            raise InputError(f"{run} exists and holds no checkpoint of this run to resume; choose an empty or new "
                             f"folder")
        _truncate_log(run / "log.jsonl", 0)
    if distributed:
        ddp.barrier()  # rank 0 has checked the folder (and truncated its log) before anyone writes
    if main:
        run.mkdir(parents=True, exist_ok=True)
        write_text_atomic(cfg_path, json.dumps(run_cfg, indent=2), overwrite=True)
    start_step = step
    val_b = _val_batch(val, config.val_windows, config.seed)
    val_b = None if val_b is None else _to(val_b, device)
    stepper = _Stepper(model, schedule, config, train_hands)
    if distributed:
        stepper.rows = ddp.shard_bounds(config.batch_size)
    meta = {"train_config": config.to_dict(), "train_hands": train_hands, "data": run_cfg["data"],
            "command": command}
    max_steps = config.max_steps if config.max_steps is not None else math.inf
    stopped_by = "max_steps"
    last: dict[str, Any] = {}
    ckpt = ck

    def checkpoint(at: int) -> Path:
        """Rank 0 writes the step-`at` checkpoint; every rank returns its path (after a barrier under DDP)."""
        path = save_state(run, step=at, model=model, optimizer=opt, scheduler=sched, meta=meta,
                          keep=config.keep, ema=ema) if main else run / "checkpoints" / f"step_{at:06d}"
        if distributed:
            ddp.barrier()
        return path

    t_loop = time.monotonic()
    log_cm = (run / "log.jsonl").open("a") if main else contextlib.nullcontext()
    with log_cm as log:
        while step < max_steps:
            if config.time_limit is not None and _any_rank(time.monotonic() - t_start >= config.time_limit,
                                                           distributed):
                stopped_by = "time_limit"
                break
            model.train()
            torch.manual_seed(_seed(config.seed, 3, step))
            b = _to(data.batch(step, config.batch_size, config.seed), device)
            if distributed:
                b = ddp.shard(b)
            foot_on = step >= config.foot_after_epoch * spe
            out = wrapped(lambda mdl, bb, f=foot_on: stepper.losses(bb, foot_on=f), b)
            opt.zero_grad(set_to_none=True)
            out["loss"].backward()
            if not torch.isfinite(out["loss"]):
                raise FloatingPointError(f"training loss became {out['loss'].item()} at step {step}")
            if config.grad_clip > 0:
                for g in opt.param_groups:
                    torch.nn.utils.clip_grad_norm_(g["params"], config.grad_clip)
            opt.step()
            sched.step()
            if ema is not None:
                ema.update(model)
            step += 1
            last = {"step": step, "lr": opt.param_groups[0]["lr"], "time": round(time.monotonic() - t_loop, 3),
                    **{k: round(float(v.detach()), 7) for k, v in out.items()}}
            if step % config.checkpoint_every == 0 or step >= max_steps:
                if main and val_b is not None:
                    last["val_loss"] = round(validation_loss(stepper, val_b, config.seed), 7)
                ckpt = checkpoint(step)
            if main:  # under data parallelism, rank 0's losses (its rows of the batch)
                log.write(json.dumps(last) + "\n")
                log.flush()
            if on_step is not None:
                on_step(step, last)
    if ckpt is None or not str(ckpt).endswith(f"step_{step:06d}"):
        ckpt = checkpoint(step)
    return TrainResult(run_dir=run, start_step=start_step, step=step, seconds=time.monotonic() - t_start,
                       stopped_by=stopped_by, checkpoint=ckpt, last=last)


@torch.no_grad()
def validation_loss(stepper: _Stepper, b: Batch, seed: int) -> float:
    """The total loss on a fixed validation batch with fixed noise (eval mode; the RNG is put back).

    The batch is whole, not a rank's shard: under data parallelism rank 0 alone computes it, with the
    noise drawn for this batch as one process draws it (not sliced as a shard of the training batch).
    """
    rng, rows = torch.get_rng_state(), stepper.rows
    stepper.model.eval()
    stepper.rows = (0, 0)
    try:
        torch.manual_seed(_seed(seed, 5))
        return float(stepper.losses(b, foot_on=False)["loss"])
    finally:
        stepper.model.train()
        stepper.rows = rows
        torch.set_rng_state(rng)
