"""Bad input gets a clear error that names the problem."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from conftest import random_dmp_params
from dmptools import ALDMP, DMP, _core, ops

SPEC = DMP()
AL = ALDMP()


def good_params(batch=2):
    return random_dmp_params(SPEC, batch, 50, 0)


@pytest.mark.parametrize("backend", ["cpp", "torch"])
def test_wrong_parameter_count(backend):
    with pytest.raises(ValueError, match=r"params must have shape \(batch, 55\).*\(2, 54\)"):
        ops.dmp_rollout(good_params()[:, :54], SPEC, 10, backend=backend)


@pytest.mark.parametrize("backend", ["cpp", "torch"])
def test_empty_batch(backend):
    with pytest.raises(ValueError, match="empty batch"):
        ops.dmp_rollout(torch.zeros(0, 55, dtype=torch.float64), SPEC, 10, backend=backend)


@pytest.mark.parametrize("backend", ["cpp", "torch"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_params(backend, bad):
    p = good_params()
    p[1, 7] = bad
    with pytest.raises(ValueError, match=r"params\[1, 7\] = (nan|inf).*finite"):
        ops.dmp_rollout(p, SPEC, 10, backend=backend)


@pytest.mark.parametrize("backend", ["cpp", "torch"])
@pytest.mark.parametrize("tau", [0.0, -1.0])
def test_non_positive_tau(backend, tau):
    p = good_params()
    p[0, 50] = tau
    with pytest.raises(ValueError, match=r"tau must be positive.*params\[0, 50\]"):
        ops.dmp_rollout(p, SPEC, 10, backend=backend)


def test_nan_tau_is_reported():
    p = good_params().numpy()
    p[0, 50] = np.nan
    with pytest.raises(ValueError, match=r"params\[0, 50\] = nan"):
        SPEC.rollout(p, 10)


@pytest.mark.parametrize("dt", [0.0, -0.01, float("nan")])
def test_bad_dt(dt):
    with pytest.raises(ValueError, match="dt must be positive"):
        DMP(dt=dt)
    with pytest.raises(ValueError, match="dt must be positive"):
        _core.dmp_rollout(SPEC.core, good_params().numpy(), 10, dt)


def test_bad_n_steps():
    with pytest.raises(ValueError, match="n_steps must be an integer >= 1"):
        ops.dmp_rollout(good_params(), SPEC, 0)


def test_lengths_out_of_range():
    targets = torch.zeros(2, 30, 2, dtype=torch.float64)
    for bad in ([30, 31], [0, 5]):
        with pytest.raises(ValueError, match=r"lengths\[\d\] = -?\d+ is outside \[1, 30\]"):
            ops.dmp_trajectory_loss(good_params(), targets, SPEC, torch.tensor(bad))
    with pytest.raises(ValueError, match=r"lengths\[1\] = 31 is outside \[1, 30\]"):
        _core.dmp_trajectory_loss(SPEC.core, good_params().numpy(), targets.numpy(), np.array([30, 31]), 0.01)


@pytest.mark.parametrize("backend", ["cpp", "torch"])
def test_non_finite_targets_inside_lengths_only(backend):
    targets = torch.zeros(2, 30, 2, dtype=torch.float64)
    targets[1, 20, 0] = float("nan")
    ops.dmp_trajectory_loss(good_params(), targets, SPEC, torch.tensor([30, 20]), backend=backend)  # padding
    with pytest.raises(ValueError, match=r"targets\[1, 20, 0\] = nan: values must be finite"):
        ops.dmp_trajectory_loss(good_params(), targets, SPEC, torch.tensor([30, 21]), backend=backend)
    grid = torch.linspace(0, 1, 30, dtype=torch.float64).expand(2, -1)
    p = torch.zeros(2, AL.n_params, dtype=torch.float64)
    ops.aldmp_path_loss(p, targets, grid, AL, torch.tensor([30, 20]), backend=backend)
    with pytest.raises(ValueError, match=r"targets\[1, 20, 0\] = nan: values must be finite"):
        ops.aldmp_path_loss(p, targets, grid, AL, torch.tensor([30, 21]), backend=backend)
    with pytest.raises(ValueError, match=r"targets\[1, 20, 0\] = nan: values must be finite"):
        ops.aldmp_path_loss(p, targets, grid[0], AL, backend=backend)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_core_finite_check_by_exponent_bits(dtype, bad):
    """The core tests finiteness by the exponent bits, vectorised: every non-finite value is caught
    at its index, in either precision and anywhere in a long row, while the largest finite values
    and subnormals pass."""
    info = torch.finfo(dtype)
    targets = torch.zeros(3, 300, 2, dtype=dtype)
    targets[0, 5, 1], targets[0, 6, 0], targets[2, 7, 1] = info.max, -info.max, info.tiny / 4
    p = good_params(3).to(dtype)
    _core.dmp_trajectory_loss(SPEC.core, p.numpy(), targets.numpy(), np.array([300, 300, 300]), 0.01)
    targets[2, 297, 1] = bad
    with pytest.raises(ValueError, match=r"targets\[2, 297, 1\] = -?(nan|inf): values must be finite"):
        _core.dmp_trajectory_loss(SPEC.core, p.numpy(), targets.numpy(), np.array([300, 300, 300]), 0.01)
    p[1, 3] = bad
    with pytest.raises(ValueError, match=r"params\[1, 3\] = -?(nan|inf): values must be finite"):
        _core.dmp_rollout(SPEC.core, p.numpy(), 10, 0.01)


def test_target_shape_mismatch():
    with pytest.raises(ValueError, match=r"targets must have shape \(2, T, 2\)"):
        ops.dmp_trajectory_loss(good_params(), torch.zeros(2, 30, 3, dtype=torch.float64), SPEC)


def test_core_rejects_wrong_dtype_and_shape_directly():
    with pytest.raises(TypeError):
        _core.dmp_rollout(SPEC.core, np.zeros((2, 55), dtype=np.int64), 10, 0.01)
    with pytest.raises(ValueError, match=r"grad_y must have shape \(batch, n_steps, n_dims\), got \(2, 10, 3\)"):
        _core.dmp_rollout_vjp(SPEC.core, good_params().numpy(), 0.01, np.zeros((2, 10, 3)))


@pytest.mark.parametrize("backend", ["cpp", "torch"])
def test_grid_must_start_at_zero_and_not_decrease(backend):
    p = torch.zeros(1, 56, dtype=torch.float64)
    with pytest.raises(ValueError, match=r"grid\[0, 0\] = 0.1.*starts at 0"):
        ops.aldmp_rollout(p, torch.tensor([[0.1, 0.5, 1.0]], dtype=torch.float64), AL, torch.tensor([3]),
                          backend=backend)
    with pytest.raises(ValueError, match=r"grid\[0\] decreases at index 2"):
        ops.aldmp_rollout(p, torch.tensor([[0.0, 0.5, 0.4]], dtype=torch.float64), AL, torch.tensor([3]),
                          backend=backend)


def test_aldmp_fit_needs_distinct_points():
    flat = np.tile([[3.0, 4.0]], (10, 1))
    flat[5:] += 1e-15
    with pytest.raises(ValueError, match=r"paths\[0\] has 1 distinct point.*at least 3"):
        AL.fit(flat[None])


def test_fit_needs_three_samples():
    with pytest.raises(ValueError, match=r"lengths\[1\] = 2 is outside \[3, 5\]"):
        SPEC.fit([np.zeros((5, 2)), np.zeros((2, 2))])


def test_spec_validation():
    with pytest.raises(ValueError, match="widths\\[1\\] = -1"):
        DMP(n_basis=2, widths=(1.0, -1.0))
    with pytest.raises(ValueError, match="3 centers given for n_basis = 2"):
        DMP(n_basis=2, centers=(1.0, 0.5, 0.2))
    with pytest.raises(ValueError, match="unknown primitive kind"):
        DMP.from_dict({"kind": "Spline"})
    with pytest.raises(ValueError, match=r"unknown DMP fields: \['bogus'\]"):
        DMP.from_dict({"kind": "DMP", "bogus": 1})


def test_spec_round_trips_through_json():
    import json

    for spec in (DMP(scale_forcing=True, n_basis=7, dt=0.02), ALDMP(n_dims=3)):
        again = type(spec).from_dict(json.loads(spec.to_json()))
        assert again == spec and type(again) is type(spec)
    with pytest.raises(ValueError, match="describes a ALDMP, not a DMP"):
        DMP.from_dict(ALDMP().to_dict())


def test_backend_name_and_device_checks():
    with pytest.raises(ValueError, match="backend must be one of"):
        ops.dmp_rollout(good_params(), SPEC, 10, backend="cuda")
    with pytest.raises(ValueError, match="needs float32/float64 CPU tensors"):
        ops.dmp_rollout(good_params().to("meta"), SPEC, 10, backend="cpp")


@pytest.mark.parametrize("dtype", [torch.float16, torch.bfloat16])
@pytest.mark.parametrize("backend", ["auto", "cpp", "torch"])
def test_half_precision_is_computed_in_float32(dtype, backend):
    p = good_params()
    targets = ops.dmp_rollout(p, SPEC, 40).detach() + 1.0
    half = p.to(dtype).requires_grad_()
    y = ops.dmp_rollout(half, SPEC, 40, backend=backend)
    assert y.dtype == dtype
    reference = ops.dmp_rollout(half.detach().double(), SPEC, 40)  # the same (rounded) parameters
    assert (y.double() - reference).abs().max() <= 2 * torch.finfo(dtype).eps * reference.abs().max()
    loss = ops.dmp_trajectory_loss(half, targets.to(dtype), SPEC, backend=backend)
    loss.backward()
    assert loss.dtype == torch.float32  # losses stay float32: a float16 one overflows above 65504
    assert half.grad.dtype == dtype and torch.isfinite(half.grad.float()).all()
    big = ops.dmp_trajectory_loss(half, (targets + 1e3).to(dtype), SPEC, backend=backend)
    assert torch.isfinite(big) and big.item() > 65504
    q = half.detach().double().requires_grad_()
    ops.dmp_trajectory_loss(q, targets.to(dtype).double(), SPEC).backward()
    torch.testing.assert_close(half.grad.double(), q.grad, rtol=0.02, atol=0.02 * q.grad.abs().max().item())


def test_lengths_must_be_integers_everywhere():
    with pytest.raises(TypeError, match="lengths must be integers, got float64"):
        AL.rollout(np.zeros((1, AL.n_params)), np.linspace(0, 1, 20)[None], lengths=[10.7])
    with pytest.raises(TypeError, match="lengths must be integers, got float32"):
        ops.aldmp_rollout(torch.zeros(1, AL.n_params, dtype=torch.float64), torch.linspace(0, 1, 20)[None],
                          AL, lengths=torch.tensor([10.7]))
    with pytest.raises(ValueError, match=r"lengths\[0\] = 21 is outside \[1, 20\]"):
        AL.rollout(np.zeros((1, AL.n_params)), np.linspace(0, 1, 20)[None], lengths=[21])


def test_a_demonstration_too_short_for_a_stable_rollout_is_refused():
    spec = DMP()
    assert spec.min_demo_samples == 14 and DMP(alpha_z=50.0).min_demo_samples == 14
    y = np.stack([np.linspace(0, 10, 30), np.linspace(0, 5, 30) ** 2], 1)
    spec.fit([y[:14]])
    message = r"demos\[1\] has 13 samples.*stability limit alpha_z dt / 4 = 0.12.*at least 14"
    with pytest.raises(ValueError, match=message):
        spec.fit([y, y[:13]])


def test_targets_requiring_grad_are_refused():
    targets = torch.zeros(2, 30, 2, dtype=torch.float64, requires_grad=True)
    with pytest.raises(ValueError, match=r"targets must not require grad.*detach"):
        ops.dmp_trajectory_loss(good_params(), targets, SPEC)


def test_shared_grid_rollout_checks_params_on_both_backends():
    p = torch.zeros(1, 56, dtype=torch.float64)
    p[0, 3] = float("nan")
    for backend in ("cpp", "torch"):
        with pytest.raises(ValueError, match=r"params\[0, 3\] = nan"):
            ops.aldmp_rollout(p, torch.linspace(0, 1, 50, dtype=torch.float64), AL, backend=backend)


def test_grid_requiring_grad_and_float_lengths_are_refused():
    p = torch.zeros(1, 56, dtype=torch.float64)
    grid = torch.linspace(0, 1, 50, dtype=torch.float64, requires_grad=True)
    with pytest.raises(ValueError, match="grid must not require grad"):
        ops.aldmp_rollout(p, grid, AL)
    with pytest.raises(TypeError, match="lengths must be integers"):
        ops.dmp_trajectory_loss(good_params(), torch.zeros(2, 30, 2, dtype=torch.float64), SPEC,
                                torch.tensor([30.0, 20.5]))
    with pytest.raises(ValueError, match="n_steps must be an integer"):
        ops.dmp_rollout(good_params(), SPEC, 10.5)


def test_schedule_needs_whole_steps():
    from dmptools.timing import quintic_schedule

    with pytest.raises(ValueError, match="not a whole number of time steps"):
        quintic_schedule(1.0, 0.4)


def test_fit_with_too_short_padded_array_names_the_problem():
    with pytest.raises(ValueError, match="demos has 2 samples per sequence; a fit needs at least 3"):
        SPEC.fit(np.zeros((1, 2, 2)))


def test_every_bound_function_has_a_stub_and_a_docstring():
    import ast
    from pathlib import Path

    stub = ast.parse((Path(_core.__file__).parent / "_core.pyi").read_text())
    stubbed = {n.name for n in stub.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    compiled = _core.load()  # the extension module of the level in use, without the dispatcher's names
    bound = {name for name in dir(compiled) if not name.startswith("_") and callable(getattr(compiled, name))}
    assert bound | {"runnable", "load"} == stubbed
    for name in bound - {"Spec"}:  # a written docstring besides pybind11's typed signature lines
        lines = getattr(compiled, name).__doc__.splitlines()
        assert any(line.startswith(f"{name}(") and "numpy" not in line and "->" in line for line in lines), name


@pytest.mark.parametrize("backend", ["cpp", "torch"])
def test_a_rollout_past_the_euler_limit_is_an_error_not_nan(backend):
    """tau 1e-6 s: explicit Euler diverges; the ops say so as DMP.rollout does, for the rollout
    and the trajectory loss alike."""
    p = good_params()
    p[1, SPEC.tau_index] = 1e-6
    with pytest.raises(ValueError, match=r"the rollout of params\[1\] diverged over 300 samples: tau = 1e-06 s"):
        ops.dmp_rollout(p, SPEC, 300, backend=backend)
    targets = torch.zeros(2, 300, 2, dtype=torch.float64)
    with pytest.raises(ValueError, match=r"the rollout of params\[1\] diverged over 300 samples"):
        ops.dmp_trajectory_loss(p, targets, SPEC, backend=backend)
    with pytest.raises(ValueError, match=r"the rollout of params\[1\] diverged"):
        SPEC.rollout(p.numpy(), 300)


def test_parameter_loss_refuses_nan_and_an_empty_batch():
    p = good_params()
    q = p.clone()
    q[0, 3] = float("nan")
    with pytest.raises(ValueError, match=r"params\[0, 3\] = nan: values must be finite"):
        ops.parameter_loss(q, p)
    with pytest.raises(ValueError, match=r"target_params\[0, 3\] = nan"):
        ops.parameter_loss(p, q)
    with pytest.raises(ValueError, match="empty batch"):
        ops.parameter_loss(p[:0], p[:0])
    with pytest.raises(ValueError, match=r"must be \(batch, P\) of one shape"):
        ops.parameter_loss(p, p[:, :5])
    assert float(ops.parameter_loss(p, p + 1)) == pytest.approx(0.5 * p.shape[1])


def test_a_path_loss_on_an_empty_grid_names_the_grid():
    p = torch.zeros(2, AL.n_params, dtype=torch.float64)
    for grid in (torch.zeros(0, dtype=torch.float64), torch.zeros(2, 0, dtype=torch.float64)):
        with pytest.raises(ValueError, match=r"grid is empty .*needs at least one point"):
            ops.aldmp_path_loss(p, torch.zeros(2, 0, 2, dtype=torch.float64), grid, AL)
