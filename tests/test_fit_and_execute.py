"""Fitting DMPs / normalized AL-DMPs to demonstrations and executing them on a time schedule."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import demo, shape_curve
from dmptools import ALDMP, DMP
from dmptools.timing import quintic_schedule

# Reproduction bounds for smooth curves of about 20 px drawn in 1-3 s at dt = 0.01 with 25
# basis functions. Measured worst cases: DMP 0.031 px (figure eight), AL-DMP 0.17 px (S-curve).
DMP_BOUND_PX = 0.05
ALDMP_BOUND_PX = 0.3


@pytest.mark.parametrize("name", ["circle", "eight", "s-curve"])
@pytest.mark.parametrize("duration", [1.0, 3.0])
def test_dmp_fit_then_rollout_reproduces_demo(name, duration):
    spec = DMP()
    y = demo(name, duration)
    params = spec.fit(y[None])
    assert params.shape == (1, 55)
    assert params[0, spec.tau_index] == pytest.approx((len(y) - 1) * spec.dt)  # tau from the duration
    np.testing.assert_array_equal(params[0, spec.layout["g"]], y[-1])
    np.testing.assert_array_equal(params[0, 53:55], y[0])
    assert np.abs(spec.rollout(params, len(y))[0] - y).max() < DMP_BOUND_PX


def test_dmp_fit_batched_ragged_equals_one_by_one():
    spec = DMP()
    demos = [demo("circle", 1.0), demo("s-curve", 2.0), demo("eight", 3.0)]
    batched = spec.fit(demos)
    for j, y in enumerate(demos):
        np.testing.assert_allclose(batched[j], spec.fit(y[None])[0], rtol=1e-12, atol=1e-9)


def test_scaled_forcing_reproduces_open_curves():
    spec = DMP(scale_forcing=True)
    y = demo("s-curve")
    assert np.abs(spec.rollout(spec.fit(y[None]), len(y))[0] - y).max() < DMP_BOUND_PX


@pytest.mark.parametrize("gap", [0.0, 1e-12, 1e-6, 1e-3])
def test_fit_stays_well_conditioned_when_goal_meets_start(gap):
    """A curve that (nearly) closes: g - y0 -> 0 in a dimension.

    Unscaled (default): reproduced as well as any other curve. Scaled: the weights would be
    f / (g - y0) and diverge; the regularised fit keeps them at the size of the unscaled ones.
    """
    _, s, _, _ = quintic_schedule(3.0, 0.01)
    y = shape_curve("circle", s * (1 - gap))
    unscaled = DMP().fit(y[None])
    assert np.abs(DMP().rollout(unscaled, len(y))[0] - y).max() < DMP_BOUND_PX
    scaled = DMP(scale_forcing=True).fit(y[None])
    assert np.all(np.isfinite(scaled))
    assert np.abs(scaled[0, :50]).max() < 2 * np.abs(unscaled[0, :50]).max()
    assert np.all(np.isfinite(DMP(scale_forcing=True).rollout(scaled, len(y))))


@pytest.mark.parametrize("name", ["circle", "eight", "s-curve"])
def test_aldmp_fit_then_rollout_reproduces_path(name):
    spec = ALDMP()
    y = demo(name)
    fit = spec.fit(y[None])
    n = int(fit.lengths[0])
    grid = fit.grid[0, :n]
    assert grid[0] == 0 and grid[-1] == 1 and np.all(np.diff(grid) > 0)
    steps = np.linalg.norm(np.diff(fit.points[0, :n], axis=0), axis=1)
    assert fit.arc_length[0] == pytest.approx(steps.sum())
    # (2.21): |y'| = L along the path
    np.testing.assert_allclose(np.linalg.norm(fit.dy[0, :n], axis=1), fit.arc_length[0], rtol=1e-9)
    path = spec.rollout(fit.params, fit.grid, fit.lengths)[0, :n]
    assert np.abs(path - fit.points[0, :n]).max() < ALDMP_BOUND_PX


def test_aldmp_fit_drops_repeated_points():
    spec = ALDMP()
    y = demo("s-curve")
    with_pauses = np.concatenate([y[:1], y[:100], y[99:100], y[99:]])  # the pen rests twice
    fit = spec.fit(with_pauses[None])
    assert fit.lengths[0] == len(y)
    np.testing.assert_allclose(fit.points[0, : len(y)], y)


def test_quintic_schedule_boundary_conditions():
    t, s, sd, sdd = quintic_schedule(2.0, 0.01)
    assert len(t) == 201 and t[-1] == pytest.approx(2.0)
    assert s[0] == 0 and s[-1] == 1
    for v in (sd, sdd):
        assert v[0] == 0 and abs(v[-1]) < 1e-12
    assert np.all(sd[1:-1] > 0)
    np.testing.assert_allclose(np.gradient(s, t)[2:-2], sd[2:-2], atol=1e-3)
    np.testing.assert_allclose(np.gradient(sd, t)[2:-2], sdd[2:-2], atol=1e-2)


def _distance_to_polyline(points: np.ndarray, line: np.ndarray, chunk: int = 64) -> np.ndarray:
    a, b = line[:-1], line[1:]
    ab = b - a
    out = []
    for p in np.array_split(points, max(1, len(points) // chunk)):
        t = np.clip(((p[:, None] - a) * ab).sum(-1) / (ab * ab).sum(-1), 0, 1)
        out.append(np.linalg.norm(p[:, None] - (a + t[..., None] * ab), axis=-1).min(axis=1))
    return np.concatenate(out)


def test_execution_traces_the_same_path_whatever_the_schedule():
    spec = ALDMP()
    fit = spec.fit(demo("eight")[None])
    reference = spec.rollout(fit.params[0], np.linspace(0, 1, 10001))
    deviations = []
    for duration, dt in [(2.0, 0.004), (2.0, 0.002), (0.5, 0.0005), (6.0, 0.006)]:
        t, y, yd, ydd = spec.execute(fit.params[0], duration, dt)
        assert t[-1] == pytest.approx(duration)
        np.testing.assert_allclose(y[0], fit.params[0, spec.layout["y0"]])
        # The same path whatever the speed, up to the first-order Euler error of the s-steps.
        max_step = 1.875 * dt / duration  # max of ds/dt * dt for the quintic schedule
        deviations.append(_distance_to_polyline(y, reference).max())
        assert deviations[-1] < 60 * max_step
        # At rest at both ends; velocities consistent with the positions.
        assert np.abs(yd[[0, -1]]).max() < 1e-9 and np.abs(ydd[[0, -1]]).max() < 1e-6 * np.abs(ydd).max()
        # y_{i+1} - y_i = ds_i y'_i exactly (Euler), and ds_i / dt = ds/dt + O(dt)
        np.testing.assert_allclose(np.diff(y, axis=0) / dt, yd[:-1], atol=2e-2 * np.abs(yd).max())
    assert deviations[0] > 1.6 * deviations[1]  # first-order convergence
    # A schedule 4x slower with the same number of samples visits exactly the same points.
    y_fast = spec.execute(fit.params[0], 0.5, 0.0005)[1]
    y_slow = spec.execute(fit.params[0], 2.0, 0.002)[1]
    np.testing.assert_allclose(y_fast, y_slow, rtol=0, atol=1e-9)
