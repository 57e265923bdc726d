"""Map a network's raw outputs to real DMP / normalized AL-DMP parameters.

A network regresses parameters in a standardised space: raw output u_k stands for
``mean_k + scale_k * u_k``, with mean and scale fitted per parameter on the training split and
stored with the model (as buffers, so they travel in every checkpoint). The losses then see real
parameters in pixels. The DMP time constant is mapped through a softplus with a floor,

    tau = tau_min + softplus(a + b u_tau),   softplus(a) = mean_tau - tau_min,   b sigmoid(a) = scale_tau,

so that u_tau = 0 gives the mean and du has the standardised slope there, yet no output can put
tau below ``tau_min``. ``tau_min = alpha_z dt / 2`` (0.24 s with the defaults) is where explicit
Euler stops overshooting (docs/math.md): no network output can make a rollout diverge or ring.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

from dmptools.primitives import ALDMP, DMP


def tau_floor(spec: DMP) -> float:
    """alpha_z dt / 2: the smallest tau whose Euler rollout neither diverges nor overshoots."""
    return spec.alpha_z * spec.dt / 2.0


def _inverse_softplus(y: float) -> float:
    return y + math.log(-math.expm1(-y))


class ParameterHead(nn.Module):
    """Raw outputs (B, P) -> real parameters (B, P); see the module docstring.

    ``tau_index`` is the position of tau (DMP) or None (AL-DMP). Until :meth:`fit` is called the
    map is the identity (mean 0, scale 1) apart from the tau floor.
    """

    def __init__(self, n_params: int, tau_index: int | None = None, tau_min: float = 0.0):
        super().__init__()
        self.n_params, self.tau_index = n_params, tau_index
        self.register_buffer("mean", torch.zeros(n_params))
        self.register_buffer("scale", torch.ones(n_params))
        self.register_buffer("tau_min", torch.tensor(float(tau_min)))
        self.register_buffer("tau_a", torch.tensor(_inverse_softplus(1.0)))
        self.register_buffer("tau_b", torch.tensor(1.0))

    @torch.no_grad()
    def fit(self, params: torch.Tensor) -> None:
        """Sets mean and scale from training parameters (B, P). A constant parameter (tau of
        s-MNIST, always 3 s) gets a scale of 1e-3 of its size, so the network can still move it."""
        params = torch.as_tensor(params, dtype=torch.float64)
        if params.ndim != 2 or params.shape[1] != self.n_params or len(params) == 0:
            raise ValueError(f"params must have shape (B, {self.n_params}) with B >= 1, got {tuple(params.shape)}")
        if not torch.isfinite(params).all():
            raise ValueError("training parameters hold NaN or inf")
        mean = params.mean(0)
        std = params.std(0, unbiased=False) if len(params) > 1 else torch.zeros_like(mean)
        scale = torch.maximum(std, 1e-3 * mean.abs()).clamp_min(1e-6)
        self.mean.copy_(mean)
        self.scale.copy_(scale)
        if self.tau_index is not None:
            t = self.tau_index
            if not (params[:, t] > self.tau_min).all():
                raise ValueError(f"training tau must exceed the floor {float(self.tau_min):.3f} s, "
                                 f"got min {float(params[:, t].min()):.3f} s")
            excess = float(mean[t] - self.tau_min)
            self.tau_a.fill_(_inverse_softplus(excess))
            self.tau_b.fill_(float(scale[t]) / (1.0 / (1.0 + math.exp(-float(self.tau_a)))))

    def forward(self, u: torch.Tensor) -> torch.Tensor:
        p = self.mean + self.scale * u
        if self.tau_index is None:
            return p
        t = self.tau_index
        tau = self.tau_min + F.softplus(self.tau_a + self.tau_b * u[:, t : t + 1])
        return torch.cat([p[:, :t], tau, p[:, t + 1 :]], dim=1)

    def standardise(self, params: torch.Tensor) -> torch.Tensor:
        """Real parameters (B, P) -> (params - mean) / scale: the space of the parameter loss."""
        return (params - self.mean) / self.scale


def head_for(spec: DMP | ALDMP) -> ParameterHead:
    """The head of a primitive spec: tau floored for a DMP, none for a normalized AL-DMP."""
    if isinstance(spec, DMP):
        return ParameterHead(spec.n_params, spec.tau_index, tau_floor(spec))
    return ParameterHead(spec.n_params)
