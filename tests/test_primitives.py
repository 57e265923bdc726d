"""Spec objects: parameter layouts, pack / unpack, and the parameter losses (2.35), (2.59)."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch

from dmptools import ALDMP, DMP, ops


def test_layout_sizes_of_the_dissertation():
    assert DMP().n_params == 55 and ALDMP().n_params == 56
    assert DMP(n_dims=3, n_basis=20).n_params == 67  # the throwing DMP
    assert DMP().core.dmp_n_params == 55 and ALDMP().core.aldmp_n_params == 56


def test_dmp_pack_unpack_round_trip_and_positions():
    spec = DMP()
    rng = np.random.default_rng(0)
    w, tau, g, y0 = rng.normal(size=(4, 2, 25)), rng.uniform(1, 3, 4), rng.normal(size=(4, 2)), rng.normal(size=(4, 2))
    p = spec.pack(w, tau, g, y0)
    assert p.shape == (4, 55)
    np.testing.assert_array_equal(p[:, 25:50], w[:, 1])  # w row-major: dimension by dimension
    np.testing.assert_array_equal(p[:, 50], tau)
    parts = spec.unpack(p)
    for name, v in dict(w=w, tau=tau, g=g, y0=y0).items():
        np.testing.assert_array_equal(parts[name], v)


def test_aldmp_pack_unpack_round_trip():
    spec = ALDMP()
    rng = np.random.default_rng(1)
    w, g, y0, dy0 = rng.normal(size=(3, 2, 25)), *(rng.normal(size=(3, 2)) for _ in range(3))
    parts = spec.unpack(spec.pack(w, g, y0, dy0))
    for name, v in dict(w=w, g=g, y0=y0, dy0=dy0).items():
        np.testing.assert_array_equal(parts[name], v)


def test_default_basis_convention():
    spec = DMP(n_basis=5, alpha_x=2.0)
    c = np.array(spec.centers)
    np.testing.assert_allclose(c, np.exp(-2.0 * np.arange(5) / 4))
    sigma = np.abs(np.diff(c)) / 2
    np.testing.assert_allclose(spec.widths, 1 / (2 * np.append(sigma, sigma[-1]) ** 2))


def test_parameter_losses_and_their_gradient():
    spec = DMP()
    p = torch.randn(6, 55, dtype=torch.float64, requires_grad=True)
    target = torch.randn(6, 55, dtype=torch.float64)
    loss = ops.DMPParameterLoss(spec)(p, target)
    torch.testing.assert_close(loss, 0.5 * ((p - target) ** 2).sum(1).mean())
    loss.backward()
    torch.testing.assert_close(p.grad, (p - target).detach() / 6)
    al = ALDMP()
    q = torch.randn(2, 56, dtype=torch.float64)
    assert ops.ALDMPParameterLoss(al, reduction="sum")(q, q + 1).item() == 0.5 * 56 * 2


def test_loss_modules_match_the_functions():
    spec, al = DMP(), ALDMP()
    p = torch.randn(3, 55, dtype=torch.float64)
    p[:, spec.tau_index] = 2.0
    targets = torch.randn(3, 100, 2, dtype=torch.float64)
    torch.testing.assert_close(ops.DMPTrajectoryLoss(spec)(p, targets), ops.dmp_trajectory_loss(p, targets, spec))
    q = torch.randn(3, 56, dtype=torch.float64)
    grid = torch.linspace(0, 1, 100, dtype=torch.float64)
    torch.testing.assert_close(ops.ALDMPPathLoss(al)(q, targets, grid), ops.aldmp_path_loss(q, targets, grid, al))


def test_pack_checks_shapes():
    import pytest

    spec = DMP()
    with pytest.raises(ValueError, match=r"w must have shape \(batch, 2, 25\), got \(2, 2, 24\)"):
        spec.pack(np.zeros((2, 2, 24)), np.ones(2), np.zeros((2, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"w must have shape \(batch, 2, 25\), got \(2, 50\)"):
        spec.pack(np.zeros((2, 50)), np.ones(2), np.zeros((2, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"tau must have shape \(2,\)"):
        spec.pack(np.zeros((2, 2, 25)), np.ones(3), np.zeros((2, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"dy0 must have shape \(1, 2\)"):
        ALDMP().pack(np.zeros((1, 2, 25)), np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 3)))


@pytest.mark.parametrize("spec", [DMP(), ALDMP(), DMP(n_dims=3, n_basis=7), ALDMP(n_dims=1, n_basis=4)])
def test_layout_names_every_parameter_once(spec):
    rng = np.random.default_rng(0)
    shapes = {"w": (spec.n_dims, spec.n_basis), "tau": ()}
    parts = {name: rng.normal(size=(4, *shapes.get(name, (spec.n_dims,)))) for name in spec.layout}
    p = spec.pack(**parts)
    covered = np.concatenate([np.arange(spec.n_params)[sl] for sl in spec.layout.values()])
    assert sorted(covered) == list(range(spec.n_params))
    for name, value in spec.unpack(p).items():
        np.testing.assert_array_equal(value, parts[name])
        np.testing.assert_array_equal(p[:, spec.layout[name]], parts[name].reshape(4, -1))


@pytest.mark.parametrize("kwargs, message", [
    ({"dt": "0.01"}, "dt must be a positive number, got '0.01'"),
    ({"dt": 0.0}, "dt must be positive and finite"),
    ({"alpha_x": 0}, "alpha_x must be positive and finite"),
    ({"alpha_z": float("nan")}, "alpha_z must be positive and finite"),
    ({"beta_z": -1.0}, "beta_z must be positive and finite"),
    ({"n_basis": 0}, "n_basis must be a positive integer"),
    ({"n_dims": 2.5}, "n_dims must be a positive integer"),
    ({"rbf_cutoff": True}, "rbf_cutoff must be a positive number"),
])
def test_bad_constants_get_messages_that_name_them(kwargs, message):
    for spec in (DMP, ALDMP):
        if "dt" in kwargs and spec is ALDMP:
            continue
        with pytest.raises(ValueError, match=re.escape(message)):
            spec(**kwargs)


def test_parameter_losses_refuse_nan_and_empty_batches():
    """A NaN in would be a NaN loss out, found only epochs later: an error naming the entry."""
    spec = DMP()
    p = torch.zeros(3, spec.n_params, dtype=torch.float64)
    bad = p.clone()
    bad[1, 4] = float("nan")
    loss = ops.DMPParameterLoss(spec)
    with pytest.raises(ValueError, match=r"params\[1, 4\] = nan"):
        loss(bad, p)
    with pytest.raises(ValueError, match=r"target_params\[1, 4\] = nan"):
        loss(p, bad)
    with pytest.raises(ValueError, match="empty batch"):
        loss(p[:0], p[:0])
    assert loss(p, p + 1).item() == pytest.approx(0.5 * spec.n_params)
