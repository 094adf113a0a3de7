"""Data-parallel training: 2 CPU processes (gloo) x batch 4 end with the weights of 1 process x batch 8.

A tiny model with BatchNorm (converted to SyncBatchNorm), Adam, gradient clipping, 3 steps, the same
initialization and data. Tolerance: parameters and BatchNorm running statistics within 1e-5 (float32
all-reduce sums in another order than one process's batch sums).
"""

from __future__ import annotations

from pathlib import Path

import pytest

torch = pytest.importorskip("torch")
dist = pytest.importorskip("torch.distributed")

from remos_sim.distributed import ddp  # noqa: E402
from remos_sim.errors import InputError  # noqa: E402

B, STEPS = 8, 3


def _model():
    # no bias before the BatchNorm: its true gradient is exactly 0 and Adam would turn float noise into
    # full-size steps, different in every summation order
    torch.manual_seed(0)
    return torch.nn.Sequential(torch.nn.Linear(6, 16, bias=False), torch.nn.BatchNorm1d(16), torch.nn.ReLU(),
                               torch.nn.Linear(16, 3))


def _data(step: int):
    g = torch.Generator().manual_seed(100 + step)
    x = torch.randn(B, 6, generator=g)
    return {"x": x, "y": torch.sin(x[:, :3]) + 0.1 * torch.randn(B, 3, generator=g)}


def _loss(model, batch):
    return ((model(batch["x"]) - batch["y"]) ** 2).mean()  # a mean over the batch: DDP's average is exact


def _train(out_dir: str) -> None:
    """Trains STEPS steps on this rank's shard; rank 0 writes the weights, every rank its own copy."""
    from safetensors.torch import save_file

    model = _model()
    wrapped = ddp.wrap(model)
    model = ddp.unwrap(wrapped)
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    for step in range(STEPS):
        batch = ddp.shard(_data(step))
        loss = wrapped(_loss, batch)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
    sd = {k: v.detach().clone().contiguous() for k, v in model.state_dict().items() if v.is_floating_point()}
    save_file(sd, str(Path(out_dir) / f"rank{ddp.rank()}.safetensors"))
    if ddp.is_main():
        save_file(sd, str(Path(out_dir) / "checkpoint.safetensors"))
    ddp.barrier()


def test_two_processes_equal_one_process(tmp_path):
    from safetensors.torch import load_file

    single, multi = tmp_path / "single", tmp_path / "multi"
    single.mkdir()
    multi.mkdir()
    ddp.spawn(_train, (str(single),), config=ddp.DistConfig(nproc=1))
    ddp.spawn(_train, (str(multi),), config=ddp.DistConfig(nproc=2, backend="gloo"))
    ref = load_file(str(single / "checkpoint.safetensors"))
    got = load_file(str(multi / "checkpoint.safetensors"))
    assert set(got) == set(ref)
    init = {k: v for k, v in _model().state_dict().items() if v.is_floating_point()}
    for k in ref:
        assert torch.allclose(got[k], ref[k], atol=1e-5, rtol=0), (k, (got[k] - ref[k]).abs().max())
        assert not torch.equal(ref[k], init[k]) or k.endswith("num_batches_tracked")  # it trained
    r1 = load_file(str(multi / "rank1.safetensors"))
    for k in ref:  # every rank holds the same weights
        assert torch.equal(r1[k], got[k])


def test_shard_covers_the_batch_once():
    x = torch.arange(12)
    parts = [ddp.shard(x, rank_=r, world=3) for r in range(3)]
    assert torch.equal(torch.cat(parts), x)
    with pytest.raises(InputError, match="multiple of the number of processes"):
        ddp.shard_bounds(10, rank_=0, world=4)


def test_config_checks():
    with pytest.raises(InputError, match="nproc"):
        ddp.DistConfig(nproc=0)
    with pytest.raises(InputError, match="backend"):
        ddp.DistConfig(backend="mpi")
