"""Pure-PyTorch integrators: the same maths as the C++ core, for tensors on any device.

Two kinds of code live here:

* the *sensitivity* implementation (``dmp_rollout``, ``dmp_rollout_vjp``, ``aldmp_*``): forward
  passes without autograd and hand-written vector-Jacobian products that integrate the
  sensitivity equations (2.43)-(2.58), (2.62)-(2.73) exactly as ``cpp/src`` does. It is the
  reference the C++ core is tested against, and the path for GPU tensors.
* ``dmp_rollout_autograd``: a plain Euler loop differentiated by autograd, the way Neural
  Dynamic Policies does it. Used as the benchmark baseline and as an independent gradient check.

Shapes: params (B, P); trajectories (B, T, d); grids (B, n).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:  # only the specs' attributes are read: no compiled extension needed here
    from dmptools.primitives import ALDMP, DMP


def _basis_tensors(spec, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    c = torch.tensor(spec.centers, dtype=like.dtype, device=like.device)
    h = torch.tensor(spec.widths, dtype=like.dtype, device=like.device)
    return c, h


def basis(x: torch.Tensor, c: torch.Tensor, h: torch.Tensor, cutoff: float, derivative: bool = False):
    """phi_k(x) = x psi_k / sum psi (2.4) for x (B,), and d phi / dx when ``derivative``.

    Exponents are shifted by their maximum and clamped at -cutoff, as in basis.hpp.
    """
    e = -h * (x[:, None] - c) ** 2
    r = torch.exp((e - e.max(dim=1, keepdim=True).values).clamp_min(-cutoff))
    r = r / r.sum(dim=1, keepdim=True)
    phi = x[:, None] * r
    if not derivative:
        return phi
    de = -2 * h * (x[:, None] - c)
    dphi = r + phi * (de - (r * de).sum(dim=1, keepdim=True))
    return phi, dphi


def _parts(spec, params: torch.Tensor) -> dict[str, torch.Tensor]:
    """params (B, P) -> views named by ``spec.layout``; w as (B, d, N), tau as (B, 1)."""
    parts = {name: params[:, sl] for name, sl in spec.layout.items()}
    parts["w"] = parts["w"].reshape(-1, spec.n_dims, spec.n_basis)
    return parts


def _dmp_parts(spec: DMP, params: torch.Tensor):
    p = _parts(spec, params)
    a = (p["g"] - p["y0"]) if spec.scale_forcing else torch.ones_like(p["g"])
    return p["w"], p["tau"], p["g"], p["y0"], a


def unit_response_step(U, Uz, G, Gz, phi, step, az: float, bz: float):
    """One Euler step of the unit responses to w_k (U, Uz) and to g (G, Gz): the twin of
    ``cpp/src/unit_response.hpp`` (2.43)-(2.47), (2.62)-(2.66). Returns the new (U, Uz, G, Gz)."""
    return (U + step * Uz, Uz + step * (az * (-bz * U - Uz) + phi),
            G + step * Gz, Gz + step * az * (bz * (1 - G) - Gz))


def dmp_rollout(spec: DMP, params: torch.Tensor, n_steps: int) -> torch.Tensor:
    """Euler rollout (2.1)-(2.3), positions (B, n_steps, d); no autograd graph is recorded."""
    with torch.no_grad():
        return _dmp_euler(spec, params, n_steps)


def dmp_rollout_autograd(spec: DMP, params: torch.Tensor, n_steps: int) -> torch.Tensor:
    """The same Euler rollout with every operation recorded by autograd (baseline)."""
    return _dmp_euler(spec, params, n_steps)


def dmp_rollout_autograd_lean(spec: DMP, params: torch.Tensor, n_steps: int) -> torch.Tensor:
    """The leanest autograd rollout we know how to write, the benchmarks' strongest baseline. The
    phase has a closed form, x_i = (1 - alpha_x dt / tau)^i, so the forcing term of every step is a
    few batched ops; the attractor is linear, so with h = dt / tau the Euler step is three fused
    multiply-adds: y' = y + h z and z' = (1 - h alpha_z) z - h alpha_z beta_z y + h (alpha_z beta_z g + f_i).
    The same discrete map as :func:`dmp_rollout` up to rounding, for the benchmarks' rollouts: it
    skips the exponent shift of :func:`basis`, so past about t = 2 tau in float32 (where every
    psi_k underflows) it gives NaN, which the ops never do."""
    az, bz, ax, dt = spec.alpha_z, spec.beta_z, spec.alpha_x, spec.dt
    c, h = _basis_tensors(spec, params)
    w, tau, g, y0, a = _dmp_parts(spec, params)
    steps = torch.arange(n_steps - 1, dtype=params.dtype, device=params.device)
    x = (1 - ax * dt / tau) ** steps  # (B, T - 1)
    psi = torch.exp(-h * (x[..., None] - c) ** 2)
    f = a[:, None] * torch.einsum("bdn,btn->btd", w, x[..., None] * psi / psi.sum(-1, keepdim=True))
    step = dt / tau  # (B, 1)
    push = step[:, None] * (az * bz * g[:, None] + f)  # (B, T - 1, d)
    keep_z, from_y = 1 - step * az, -step * az * bz
    y, z = y0, torch.zeros_like(y0)
    ys = [y]
    for i in range(n_steps - 1):
        y, z = torch.addcmul(y, step, z), torch.addcmul(torch.addcmul(push[:, i], keep_z, z), from_y, y)
        ys.append(y)
    return torch.stack(ys, dim=1)


def _dmp_euler(spec: DMP, params: torch.Tensor, n_steps: int) -> torch.Tensor:
    az, bz, ax, dt = spec.alpha_z, spec.beta_z, spec.alpha_x, spec.dt
    c, h = _basis_tensors(spec, params)
    w, tau, g, y0, a = _dmp_parts(spec, params)
    x = torch.ones_like(tau[:, 0])
    y, z = y0, torch.zeros_like(y0)
    ys = [y]
    for _ in range(n_steps - 1):
        phi = basis(x, c, h, spec.rbf_cutoff)
        f = torch.einsum("bdn,bn->bd", w, phi)
        zdot = (az * (bz * (g - y) - z) + a * f) / tau
        y = y + dt / tau * z
        z = z + dt * zdot
        x = x * (1 - ax * dt / tau[:, 0])
        ys.append(y)
    return torch.stack(ys, dim=1)


def dmp_rollout_vjp(spec: DMP, params: torch.Tensor, grad_y: torch.Tensor) -> torch.Tensor:
    """sum_i grad_y[:, i] . dy_i / dparams (B, P), by forward sensitivities (dmp.cpp sums the
    weights' part by the discrete adjoint: the same derivative, docs/math.md)."""
    az, bz, ax, dt = spec.alpha_z, spec.beta_z, spec.alpha_x, spec.dt
    d, N = spec.n_dims, spec.n_basis
    n_steps = grad_y.shape[1]
    with torch.no_grad():
        c, h = _basis_tensors(spec, params)
        w, tau, g, y0, a = _dmp_parts(spec, params)
        inv_tau = 1 / tau
        step = dt * inv_tau  # (B, 1)
        B = params.shape[0]
        zeros = lambda *s: torch.zeros(B, *s, dtype=params.dtype, device=params.device)
        x, x_tau, G, Gz = torch.ones(B, 1, dtype=params.dtype, device=params.device), zeros(1), zeros(1), zeros(1)
        y, z, y_tau, z_tau = y0.clone(), zeros(d), zeros(d), zeros(d)
        U, Uz = zeros(N), zeros(N)
        M, eG, e_sum, e_tau = zeros(d, N), zeros(d), zeros(d), zeros(1)
        for i in range(n_steps):
            e = grad_y[:, i]
            M += e[:, :, None] * U[:, None, :]
            eG += G * e
            e_sum += e
            e_tau += (e * y_tau).sum(1, keepdim=True)
            if i + 1 == n_steps:
                break
            phi, dphi = basis(x[:, 0], c, h, spec.rbf_cutoff, derivative=True)
            f = torch.einsum("bdn,bn->bd", w, phi)
            f_tau = x_tau * torch.einsum("bdn,bn->bd", w, dphi)
            zdot = (az * (bz * (g - y) - z) + a * f) * inv_tau
            z_tau_next = z_tau + step * (az * (-bz * y_tau - z_tau) + a * f_tau - zdot)
            y_tau = y_tau + step * (z_tau - inv_tau * z)
            z_tau = z_tau_next
            x_tau = x_tau * (1 - ax * step) + ax * step * inv_tau * x
            U, Uz, G, Gz = unit_response_step(U, Uz, G, Gz, phi, step, az, bz)
            y = y + step * z
            z = z + dt * zdot
            x = x * (1 - ax * step)
        gw = a[:, :, None] * M
        gg, gy0 = eG, e_sum - eG
        if spec.scale_forcing:
            wM = (w * M).sum(2)
            gg, gy0 = gg + wM, gy0 - wM
        return _assemble(spec, B, w=gw, tau=e_tau, g=gg, y0=gy0)


def _assemble(spec, batch: int, **parts) -> torch.Tensor:
    """The inverse of _parts: per-part gradients -> (B, P) in ``spec.layout`` order."""
    return torch.cat([parts[name].reshape(batch, -1) for name in spec.layout], dim=1)


def _aldmp_parts(spec: ALDMP, params: torch.Tensor):
    p = _parts(spec, params)
    return p["w"], p["g"], p["y0"], p["dy0"]


def aldmp_rollout(spec: ALDMP, params: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """Euler rollout of (2.17)-(2.19) on grids (B, n): path (B, n, d); no autograd graph."""
    with torch.no_grad():
        return _aldmp_euler(spec, params, grid)


def aldmp_rollout_autograd(spec: ALDMP, params: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """The same rollout with every operation recorded by autograd (baseline)."""
    return _aldmp_euler(spec, params, grid)


def _aldmp_euler(spec: ALDMP, params: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    az, bz, ax = spec.alpha_z, spec.beta_z, spec.alpha_x
    c, h = _basis_tensors(spec, params)
    w, g, y0, dy0 = _aldmp_parts(spec, params)
    x = torch.ones_like(params[:, 0])
    y, z = y0, dy0
    ys = [y]
    for i in range(grid.shape[1] - 1):
        ds = (grid[:, i + 1] - grid[:, i])[:, None]
        phi = basis(x, c, h, spec.rbf_cutoff)
        zp = az * (bz * (g - y) - z) + torch.einsum("bdn,bn->bd", w, phi)
        y, z = y + ds * z, z + ds * zp
        x = x * (1 - ax * ds[:, 0])
        ys.append(y)
    return torch.stack(ys, dim=1)


def aldmp_unit_responses(spec: ALDMP, grid: torch.Tensor) -> torch.Tensor:
    """A (B, n, N + 3): y_l(s_i) = A[:, i] . [w_l, g_l, y0_l, y'0_l] for grids (B, n) (2.62)-(2.73)."""
    az, bz, ax = spec.alpha_z, spec.beta_z, spec.alpha_x
    with torch.no_grad():
        c, h = _basis_tensors(spec, grid)
        B, N = grid.shape[0], spec.n_basis
        zeros = lambda *s: torch.zeros(B, *s, dtype=grid.dtype, device=grid.device)
        x = torch.ones(B, dtype=grid.dtype, device=grid.device)
        U, Uz, G, Gz, Z, Zz = zeros(N), zeros(N), zeros(1), zeros(1), zeros(1), zeros(1) + 1
        rows = []
        for i in range(grid.shape[1]):
            rows.append(torch.cat([U, G, 1 - G, Z], dim=1))
            if i + 1 == grid.shape[1]:
                break
            ds = (grid[:, i + 1] - grid[:, i])[:, None]
            phi = basis(x, c, h, spec.rbf_cutoff)
            U, Uz, G, Gz = unit_response_step(U, Uz, G, Gz, phi, ds, az, bz)
            Z, Zz = Z + ds * Zz, Zz + ds * az * (-bz * Z - Zz)
            x = x * (1 - ax * ds[:, 0])
        return torch.stack(rows, dim=1)


def aldmp_stack_params(spec: ALDMP, params: torch.Tensor) -> torch.Tensor:
    """params (B, P) -> (B, N + 3, d): columns [w_l; g_l; y0_l; y'0_l] matching the unit responses."""
    w, g, y0, dy0 = _aldmp_parts(spec, params)
    return torch.cat([w.transpose(1, 2), g[:, None], y0[:, None], dy0[:, None]], dim=1)


def aldmp_rollout_vjp(spec: ALDMP, params: torch.Tensor, grid: torch.Tensor, grad_y: torch.Tensor) -> torch.Tensor:
    """sum_i grad_y[:, i] . dy_i / dparams (B, P) from the unit responses."""
    with torch.no_grad():
        A = aldmp_unit_responses(spec, grid)                 # (B, n, N + 3)
        Gp = torch.einsum("bnk,bnd->bkd", A, grad_y)         # d/d[w; g; y0; y'0] per dimension
        N = spec.n_basis
        return _assemble(spec, params.shape[0], w=Gp[:, :N].transpose(1, 2), g=Gp[:, N], y0=Gp[:, N + 1],
                         dy0=Gp[:, N + 2])
