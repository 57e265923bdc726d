"""The four training losses of section 2.3 and the pixel error every run reports, per sample.

* ``parameter`` (2.35 / 2.59): half the squared distance between predicted and target
  parameters. With ``space="standardised"`` (default) each parameter is divided by its training
  scale first: in raw units the DMP weights (standard deviation ~1e4 on s-MNIST) would outweigh
  start and goal (~5 px) by seven orders of magnitude, and the network would learn the weights
  only. The authors' code scales its outputs before this loss too. ``space="raw"`` is (2.35)
  on the raw values.
* ``trajectory`` (2.36): the DMP rollout against the time-sampled trajectory (fused C++ op).
* ``path`` (2.60): the normalized AL-DMP rollout on each sample's arc-length grid against its path.
"""

from __future__ import annotations

import torch

from dmptools import ops
from dmptools.nets.head import ParameterHead
from dmptools.primitives import DMP
from dmptools.training.data import Split


def sample_losses(kind: str, params: torch.Tensor, batch: Split, spec, head: ParameterHead,
                  space: str = "standardised") -> torch.Tensor:
    """Loss of each sample (B,) for predicted real parameters (B, P)."""
    if kind == "parameter":
        if space == "standardised":
            return ops.parameter_loss(head.standardise(params), head.standardise(batch.params), reduction="none")
        return ops.parameter_loss(params, batch.params, reduction="none")
    if kind == "trajectory":
        return ops.dmp_trajectory_loss(params, batch.points, spec, batch.lengths, reduction="none")
    if kind == "path":
        return ops.aldmp_path_loss(params, batch.points, batch.grid, spec, batch.lengths, reduction="none")
    raise ValueError(f"unknown loss {kind!r}")


@torch.no_grad()
def sample_errors_px(params: torch.Tensor, batch: Split, spec) -> torch.Tensor:
    """Mean distance (px) between the rollout and the target at the target's samples, (B,).

    DMP: at the trajectory's time samples; AL-DMP: at the path's arc-length grid points. One
    scale for every loss, so parameter-loss and trajectory-loss runs compare directly."""
    if isinstance(spec, DMP):
        y = ops.dmp_rollout(params, spec, batch.points.shape[1])
    else:
        y = ops.aldmp_rollout(params, batch.grid, spec, lengths=batch.lengths)
    mask = torch.arange(y.shape[1], device=y.device)[None, :] < batch.lengths.to(y.device)[:, None]
    dist = torch.linalg.vector_norm(y - batch.points, dim=2)
    return (torch.where(mask, dist, torch.zeros((), device=y.device, dtype=dist.dtype)).sum(1)
            / batch.lengths.to(y.device))
