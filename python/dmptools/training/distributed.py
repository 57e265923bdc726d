"""Data-parallel training under ``torchrun``: process group, shards and sums across ranks.

Started by ``torchrun --nproc_per_node=N -m dmptools train ...``, every process reads the same
data, takes its shard of every global batch, and DistributedDataParallel averages the gradients
(gloo on CPU, NCCL on GPUs). Without torchrun (no WORLD_SIZE in the environment) everything here
is a no-op for a single process.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class World:
    rank: int = 0
    size: int = 1
    local_rank: int = 0
    device: str = "cpu"  # where the collectives' tensors live (CUDA for NCCL)

    @property
    def main(self) -> bool:
        """Rank 0: the only process that writes the run."""
        return self.rank == 0

    def shard(self, idx: torch.Tensor) -> torch.Tensor:
        """This rank's part of a global batch (strided, so shards differ by at most one)."""
        return idx[self.rank :: self.size]

    def sum(self, *values: float) -> list[float]:
        """Element-wise sums over ranks of a few numbers."""
        if self.size == 1:
            return list(values)
        t = torch.tensor(values, dtype=torch.float64, device=self.device)
        dist.all_reduce(t)
        return t.cpu().tolist()

    def barrier(self) -> None:
        """Waits for every rank (before the process group is taken down)."""
        if self.size > 1:
            dist.barrier()

    def gather(self, value: int) -> list[int]:
        """An integer of every rank, in rank order (a tensor all-gather: nothing is unpickled)."""
        if self.size == 1:
            return [value]
        out = [torch.zeros(1, dtype=torch.int64, device=self.device) for _ in range(self.size)]
        dist.all_gather(out, torch.tensor([value], dtype=torch.int64, device=self.device))
        return [int(t) for t in out]


def setup(device: torch.device) -> World:
    """Joins the process group that torchrun describes (env:// rendezvous), if any. On CUDA each
    process takes the GPU of its LOCAL_RANK."""
    size = int(os.environ.get("WORLD_SIZE", "1"))
    if size <= 1:
        return World(device=str(device))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    if device.type == "cuda":
        device = torch.device("cuda", local_rank)
        torch.cuda.set_device(device)
    if not dist.is_initialized():
        dist.init_process_group(backend="nccl" if device.type == "cuda" else "gloo")
    return World(dist.get_rank(), dist.get_world_size(), local_rank, str(device))


def teardown(world: World) -> None:
    if world.size > 1 and dist.is_initialized():
        dist.destroy_process_group()
