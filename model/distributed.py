"""Data-parallel training across processes: DistributedDataParallel under torchrun.

`torchrun --nproc-per-node N -m efgcn train ...` (or `efgcn train --nproc N`, which runs
that) starts N ranks; torchrun's environment (RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR,
MASTER_PORT) selects this path, a single process never touches torch.distributed. NCCL on
CUDA devices (rank r on cuda:LOCAL_RANK), gloo on the CPU.

What makes N ranks train the model one process trains with the same global batch:

* the batches: every rank holds the whole (identically augmented) training set and draws
  the same epoch order; global batch k is the single process's batch k and rank r takes its
  positions r, r + N, ... (`GlobalBatchSampler`, a DistributedSampler without padding);
* the loss: each rank's summed cross entropy × N / (global batch size), so DDP's gradient
  average is the gradient of the global batch's mean loss, whatever the split;
* BatchNorm: conv1's statistics come from the message-code histogram, all-reduced (integer
  counts: the same statistics as one process, exactly); the pooled layers' sums and sums of
  squares are all-reduced with their gradients (`Sync.sum`), as SyncBatchNorm does;
* QAT observers: the batch maximum and minimum are all-reduced (`Sync.max`/`min`);
* dropout: every rank draws the mask of the whole global batch from the same generator and
  keeps its rows (`ShardDropout`), so it is the single process's mask.

What remains different is float summation order (two half-batch gradients added by the
all-reduce instead of one sum), so weights agree to float rounding, not bit for bit
(tests/test_distributed.py states the tolerance).
"""
from __future__ import annotations

import dataclasses
import os

import numpy as np
import torch
import torch.distributed as dist
from torch import nn
from torch.utils.data.distributed import DistributedSampler

ENV = ("RANK", "WORLD_SIZE", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT")


@dataclasses.dataclass
class Dist:
    """This process's place in the run (a single process: rank 0 of 1)."""
    rank: int = 0
    world: int = 1
    local_rank: int = 0
    group: object = None          # the group of the model's statistics (apart from DDP's)
    objects: object = None        # a gloo group for Python objects (augmented graphs)

    @property
    def enabled(self) -> bool:
        return self.world > 1

    @property
    def main(self) -> bool:
        return self.rank == 0


def launched() -> bool:
    """True under torchrun with more than one rank."""
    return int(os.environ.get("WORLD_SIZE", "1")) > 1


def device_for(name: str, local_rank: int) -> torch.device:
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    dev = torch.device(name)
    if dev.type == "cuda" and dev.index is None:
        dev = torch.device("cuda", local_rank)        # one device per rank on a node
    return dev


def init(device_name: str) -> tuple[Dist, torch.device]:
    """Join the run torchrun started (env:// rendezvous); the device of this rank."""
    rank, world = int(os.environ["RANK"]), int(os.environ["WORLD_SIZE"])
    local = int(os.environ.get("LOCAL_RANK", "0"))
    device = device_for(device_name, local)
    backend = "nccl" if device.type == "cuda" else "gloo"
    if device.type == "cuda":
        torch.cuda.set_device(device)
    if not dist.is_initialized():
        kw = {"device_id": device} if device.type == "cuda" else {}
        dist.init_process_group(backend, **kw)
    group = dist.new_group(backend=backend)
    objects = group if backend == "gloo" else dist.new_group(backend="gloo")
    return Dist(rank, world, local, group, objects), device


def close() -> None:
    if dist.is_initialized():
        dist.destroy_process_group()


def gather_objects(obj, d: Dist) -> list:
    """Every rank's `obj`, in rank order, on every rank (over gloo: host memory, also in
    an NCCL run)."""
    out = [None] * d.world
    dist.all_gather_object(out, obj, group=d.objects)
    return out


def broadcast(obj, d: Dist):
    """Rank 0's `obj` on every rank (pickled: ranks trust each other)."""
    box = [obj]
    dist.broadcast_object_list(box, src=0)
    return box[0]


class _AllReduceSum(torch.autograd.Function):
    """Sum over ranks; the gradient of every rank's input is the sum of the gradients."""

    @staticmethod
    def forward(ctx, x, group):
        ctx.group = group
        y = x.clone()
        dist.all_reduce(y, group=group)
        return y

    @staticmethod
    def backward(ctx, g):
        g = g.contiguous().clone()
        dist.all_reduce(g, group=ctx.group)
        return g, None


class Sync:
    """The model's cross-rank reductions (EFGCN.sync): sums with gradients, max, min."""

    def __init__(self, group):
        self.group = group

    def sum(self, x: torch.Tensor) -> torch.Tensor:
        return _AllReduceSum.apply(x, self.group)

    def _reduce(self, v: float, op) -> float:
        t = torch.tensor([float(v)], dtype=torch.float64,
                         device="cuda" if dist.get_backend(self.group) == "nccl" else "cpu")
        dist.all_reduce(t, op=op, group=self.group)
        return float(t)

    def max(self, v: float) -> float:
        return self._reduce(v, dist.ReduceOp.MAX)

    def min(self, v: float) -> float:
        return self._reduce(v, dist.ReduceOp.MIN)


class ShardDropout(nn.Module):
    """Dropout of this rank's rows of the global batch: the mask is drawn for the whole
    global batch (as nn.Dropout draws it in one process: bernoulli_(1 - p) / (1 - p)) and
    the rows `rows` kept. The train loop sets `rows` and `global_n` per batch."""

    def __init__(self, p: float):
        super().__init__()
        self.p = p
        self.rows: torch.Tensor | None = None
        self.global_n = 0

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0 or self.global_n == 0:
            return z
        noise = torch.empty((self.global_n, z.shape[1]), dtype=z.dtype, device=z.device)
        noise.bernoulli_(1 - self.p).div_(1 - self.p)
        return z * noise[self.rows]


class GlobalBatchSampler(DistributedSampler):
    """This rank's share of the engine's epoch order, batch by batch, without the padding
    and reshuffling of the stock DistributedSampler (either would change the global batches
    away from the single process's)."""

    def __init__(self, n: int, batch_size: int, d: Dist):
        super().__init__(range(n), num_replicas=d.world, rank=d.rank, shuffle=False,
                         drop_last=False)
        self.n, self.batch_size = n, batch_size
        self.order = np.arange(n)

    def set_order(self, order: np.ndarray) -> None:
        self.order = np.asarray(order)

    def batches(self):
        """(global batch size, this rank's positions in it, its sample indices) per batch."""
        for a in range(0, self.n, self.batch_size):
            g = self.order[a:a + self.batch_size]
            rows = np.arange(self.rank, len(g), self.num_replicas)
            yield len(g), rows, g[rows]

    def __iter__(self):
        return (int(i) for _, _, idx in self.batches() for i in idx)

    def __len__(self) -> int:
        return sum(len(idx) for _, _, idx in self.batches())


def reduce_sums(values, d: Dist, device) -> list[float]:
    """Sums over ranks of a few numbers (training loss, correct, seen)."""
    t = torch.tensor([float(v) for v in values], dtype=torch.float64, device=device)
    dist.all_reduce(t, group=d.group)
    return [float(v) for v in t.cpu()]
