"""Data-parallel training with ``torch.distributed``: N workers, one global batch, rank-0 checkpoints.

Two ways in, one code path:
  - ``remos-sim train ... --nproc N`` calls :func:`spawn`, which starts N local processes with
    ``torch.multiprocessing.spawn`` and a free TCP port (gloo on the CPU, NCCL on GPUs);
  - ``torchrun --nproc-per-node N -m remos_sim.cli train ...`` (or a cluster launcher setting RANK,
    WORLD_SIZE, MASTER_ADDR, MASTER_PORT) is picked up by :func:`init_from_env` (``env://``).

Each rank computes the loss on its slice of the global batch (:func:`shard`: rank r of N gets rows
``[r B/N, (r+1) B/N)``), and :func:`wrap` puts the model in ``DistributedDataParallel``, which averages
the gradients over the ranks in backward. A loss that is a mean over the batch therefore gets exactly
the gradient of the single-process batch of B, and every rank steps the same optimizer to the same
weights. BatchNorm layers become ``SyncBatchNorm`` so their batch statistics are those of the global
batch too. Only rank 0 writes checkpoints and logs (:func:`is_main`); the others wait at a barrier.

The trainer's methods (``denoise_body``, ``denoise_hands``, ...) are not ``forward``; DDP only syncs
gradients of work done inside ``forward`` of the wrapped module, so :func:`wrap` wraps a
step module whose ``forward(fn, *args)`` runs ``fn(model, *args)``: the whole loss of a step.
"""

from __future__ import annotations

import dataclasses
import os
import socket
from collections.abc import Callable
from typing import Any

from remos_sim.errors import InputError

BACKENDS = ("gloo", "nccl")


@dataclasses.dataclass(frozen=True, kw_only=True)
class DistConfig:
    """A data-parallel run.

    Attributes:
      nproc: processes to start on this machine (``--nproc``); 1 runs in-process without a group.
      backend: ``gloo`` (CPU) or ``nccl`` (GPUs); None: NCCL where CUDA is available, else gloo.
      master_addr, master_port: the rendezvous of :func:`spawn` (port None: a free one).
      timeout_s: how long collective operations wait for the other ranks [s].
    """

    nproc: int = 1
    backend: str | None = None
    master_addr: str = "127.0.0.1"
    master_port: int | None = None
    timeout_s: float = 600.0

    def __post_init__(self) -> None:
        if self.nproc < 1:
            raise InputError(f"nproc must be at least 1, got {self.nproc}")
        if self.backend is not None and self.backend not in BACKENDS:
            raise InputError(f"backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}")


def default_backend() -> str:
    import torch

    return "nccl" if torch.cuda.is_available() else "gloo"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def is_initialized() -> bool:
    import torch.distributed as dist

    return dist.is_available() and dist.is_initialized()


def rank() -> int:
    """This process's rank (0 without a process group)."""
    import torch.distributed as dist

    return dist.get_rank() if is_initialized() else 0


def world_size() -> int:
    """Ranks in the group (1 without a process group)."""
    import torch.distributed as dist

    return dist.get_world_size() if is_initialized() else 1


def is_main() -> bool:
    """Whether this process writes checkpoints, logs and progress (rank 0)."""
    return rank() == 0


def barrier() -> None:
    import torch.distributed as dist

    if is_initialized():
        dist.barrier()


def under_torchrun() -> bool:
    """Whether the environment holds a ``torchrun``-style rendezvous (RANK and WORLD_SIZE set)."""
    return "RANK" in os.environ and "WORLD_SIZE" in os.environ


def init_from_env(backend: str | None = None, *, timeout_s: float = 600.0) -> tuple[int, int]:
    """Joins the process group of a ``torchrun`` / cluster launch (``env://``); returns (rank, world size).

    Sets the CUDA device to LOCAL_RANK under NCCL.
    """
    import datetime

    import torch
    import torch.distributed as dist

    if not under_torchrun():
        raise InputError("no torchrun environment: RANK and WORLD_SIZE (and MASTER_ADDR, MASTER_PORT) must be set")
    backend = backend or default_backend()
    if backend == "nccl":
        torch.cuda.set_device(int(os.environ.get("LOCAL_RANK", 0)))
    if not is_initialized():
        dist.init_process_group(backend, init_method="env://", timeout=datetime.timedelta(seconds=timeout_s))
    return rank(), world_size()


def shutdown() -> None:
    import torch.distributed as dist

    if is_initialized():
        dist.destroy_process_group()


def _worker(local_rank: int, cfg: DistConfig, port: int, fn: Callable[..., Any], args: tuple) -> None:
    os.environ.update(MASTER_ADDR=cfg.master_addr, MASTER_PORT=str(port), RANK=str(local_rank),
                      LOCAL_RANK=str(local_rank), WORLD_SIZE=str(cfg.nproc), LOCAL_WORLD_SIZE=str(cfg.nproc))
    init_from_env(cfg.backend, timeout_s=cfg.timeout_s)
    try:
        fn(*args)
    finally:
        shutdown()


def spawn(fn: Callable[..., Any], args: tuple = (), *, config: DistConfig) -> None:
    """Runs ``fn(*args)`` in `config.nproc` processes that form one process group.

    `fn` must be picklable (a module-level function). With nproc 1 it runs here, without a group.
    A failing rank raises here (``torch.multiprocessing.ProcessRaisedException``) after all stop.
    """
    import torch.multiprocessing as mp

    if config.nproc == 1:
        fn(*args)
        return
    backend = config.backend or default_backend()
    if backend == "nccl":
        import torch

        if torch.cuda.device_count() < config.nproc:
            raise InputError(f"--nproc {config.nproc} with NCCL needs {config.nproc} GPUs, found "
                             f"{torch.cuda.device_count()}")
    cfg = dataclasses.replace(config, backend=backend)
    mp.spawn(_worker, args=(cfg, config.master_port or free_port(), fn, args), nprocs=config.nproc, join=True)


def shard_bounds(batch_size: int, *, rank_: int | None = None, world: int | None = None) -> tuple[int, int]:
    """[start, stop) rows of the global batch that rank `rank_` of `world` computes.

    Raises:
      InputError: the batch does not split evenly (then per-rank means would not average to the
        global mean).
    """
    r = rank() if rank_ is None else rank_
    n = world_size() if world is None else world
    if batch_size % n:
        raise InputError(f"the batch size {batch_size} must be a multiple of the number of processes {n}")
    per = batch_size // n
    return r * per, (r + 1) * per


def shard(x, *, rank_: int | None = None, world: int | None = None):
    """This rank's rows of a global batch: a tensor (B, ...) or a dataclass / dict / tuple of them."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return type(x)(**{f.name: shard(getattr(x, f.name), rank_=rank_, world=world)
                          for f in dataclasses.fields(x)})
    if isinstance(x, dict):
        return {k: shard(v, rank_=rank_, world=world) for k, v in x.items()}
    if isinstance(x, tuple | list):
        return type(x)(shard(v, rank_=rank_, world=world) for v in x)
    if x is None:  # an absent optional field
        return None
    a, b = shard_bounds(int(x.shape[0]), rank_=rank_, world=world)
    return x[a:b]


def _step_module_class():
    import torch

    class _StepModule(torch.nn.Module):
        """``forward(fn, *args, **kw) = fn(module, *args, **kw)``: a whole training step under DDP."""

        def __init__(self, module: torch.nn.Module) -> None:
            super().__init__()
            self.module = module

        def forward(self, fn, *args, **kw):
            return fn(self.module, *args, **kw)

    return _StepModule


def wrap(model, *, sync_batchnorm: bool = True, find_unused_parameters: bool = True):
    """`model` for data-parallel steps: ``wrapped(loss_fn, batch)`` runs ``loss_fn(model, batch)``.

    Without a process group it returns a plain (non-DDP) wrapper with the same call, so the trainer
    has one code path. BatchNorm layers get the statistics of the global batch: ``SyncBatchNorm`` on
    GPUs (a converted copy: take the model back with :func:`unwrap`), :func:`convert_global_batchnorm`
    on the CPU (in place; parameter names unchanged).

    Args:
      find_unused_parameters: DDP's flag; True because the hand stage sits idle on body-only data.
    """
    import torch

    step = _step_module_class()
    if not is_initialized():
        return step(model)
    device_ids = None
    if next(model.parameters()).is_cuda:
        device_ids = [torch.cuda.current_device()]
        if sync_batchnorm:
            model = torch.nn.SyncBatchNorm.convert_sync_batchnorm(model)
    elif sync_batchnorm:  # torch's SyncBatchNorm is GPU-only
        convert_global_batchnorm(model)
    return torch.nn.parallel.DistributedDataParallel(step(model), device_ids=device_ids,
                                                     find_unused_parameters=find_unused_parameters)


def unwrap(wrapped):
    """The model inside :func:`wrap`'s result (for checkpoints and evaluation)."""
    inner = getattr(wrapped, "module", wrapped)  # DDP -> StepModule
    return getattr(inner, "module", inner)  # StepModule -> model


def broadcast_state(model) -> None:
    """Copies rank 0's parameters and buffers to every rank (e.g. after rank 0 alone loaded a checkpoint)."""
    import torch.distributed as dist

    if not is_initialized():
        return
    for t in list(model.parameters()) + list(model.buffers()):
        dist.broadcast(t.data, src=0)


def _global_bn_forward(self, x):
    """BatchNorm over the batch of all ranks: the per-channel sums are all-reduced (with autograd)."""
    import torch
    import torch.nn.functional as F
    from torch.distributed.nn.functional import all_reduce

    if not self.training or not is_initialized():
        return type(self).__mro__[1].forward(self, x)
    C = x.shape[1]
    dims = [d for d in range(x.ndim) if d != 1]
    xd = x.double()  # float64 sums: the global mean and variance as accurate as one process's
    n_local = torch.tensor([x.numel() / C], dtype=torch.float64)
    stats = all_reduce(torch.cat([xd.sum(dims), (xd * xd).sum(dims), n_local]))
    n = stats[-1]
    mean = stats[:C] / n
    var = (stats[C : 2 * C] / n - mean * mean).clamp_min(0.0)  # biased, as BatchNorm normalizes with
    if self.track_running_stats and self.running_mean is not None:
        with torch.no_grad():
            self.num_batches_tracked += 1
            m = self.momentum if self.momentum is not None else 1.0 / float(self.num_batches_tracked)
            self.running_mean.mul_(1 - m).add_(m * mean.to(self.running_mean.dtype))
            self.running_var.mul_(1 - m).add_(m * (var * n / (n - 1)).to(self.running_var.dtype))
    shape = [1, C] + [1] * (x.ndim - 2)
    y = ((xd - mean.view(shape)) / torch.sqrt(var.view(shape) + self.eps)).to(x.dtype)
    if self.affine:
        y = y * self.weight.view(shape) + self.bias.view(shape)
    del F
    return y


def convert_global_batchnorm(model) -> int:
    """Makes every BatchNorm layer of `model` use the global batch's statistics in training (in place:
    the layer's class becomes a subclass with an all-reducing forward; parameters, buffers and
    state-dict names stay). Returns the number of layers converted."""
    import torch

    n = 0
    for mod in model.modules():
        cls = type(mod)
        if isinstance(mod, torch.nn.modules.batchnorm._BatchNorm) and not getattr(cls, "_remos_global", False):
            mod.__class__ = type(f"Global{cls.__name__}", (cls,), {"forward": _global_bn_forward,
                                                                   "_remos_global": True})
            n += 1
    return n
