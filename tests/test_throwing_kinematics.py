"""Throwing arm kinematics, ball flight and the throwing polynomial (3.20-3.27)."""

from __future__ import annotations

import numpy as np
import pytest

from dmptools.throwing import Arm, flight, height_at, release, start_of_throw, throw_polynomial, throw_timing
from dmptools.throwing.ballistics import G


def test_forward_kinematics_of_known_postures():
    arm = Arm()
    up = arm.fk([0.0, 0.0, 0.0])
    assert np.allclose(up, [0.0, arm.shoulder_height + arm.reach])
    forward = arm.fk([-np.pi / 2, 0.0, 0.0])  # the whole arm horizontal, pointing at the target
    assert np.allclose(forward, [arm.reach, arm.shoulder_height])
    assert np.allclose(arm.fk([np.pi / 2, 0.0, 0.0]), [-arm.reach, arm.shoulder_height])  # positive: back
    elbow = arm.joints([-np.pi / 2, np.pi / 2, 0.0])  # forearm and hand straight up again
    assert np.allclose(elbow[1], [arm.links[0], arm.shoulder_height])
    assert np.allclose(elbow[3], [arm.links[0], arm.shoulder_height + arm.links[1] + arm.links[2]])


def test_jacobian_against_finite_differences():
    arm = Arm()
    rng = np.random.default_rng(0)
    q = rng.uniform(-1.5, 1.5, (20, 3))
    J = arm.jacobian(q)
    eps = 1e-6
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = eps
        fd = (arm.fk(q + dq) - arm.fk(q - dq)) / (2 * eps)
        assert np.allclose(J[:, :, j], fd, atol=1e-8)


def test_limits_and_floor():
    arm = Arm()
    assert arm.within_limits([0.0, 0.0, 0.0]) and not arm.within_limits([2.0, 0.0, 0.0])
    assert not arm.within_limits([0.0, 0.0, 0.0], qd=[0.0, 7.0, 0.0])
    assert arm.above_floor([0.0, 0.0, 0.0]) and not arm.above_floor([np.pi / 2, np.pi / 2, 0.0])
    with pytest.raises(ValueError, match="shape"):
        arm.fk([0.0, 0.0])
    with pytest.raises(ValueError, match="NaN"):
        arm.fk([0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="q_min"):
        Arm(q_min=(1.0, 0.0, 0.0), q_max=(0.0, 1.0, 1.0))


@pytest.mark.parametrize("alpha_deg", [-35.0, -60.0, -89.0])
def test_release_reaches_the_target_at_the_requested_angle(alpha_deg):
    rng = np.random.default_rng(1)
    p_r = np.column_stack([rng.uniform(-0.2, 0.5, 50), rng.uniform(0.5, 1.8, 50)])
    target = np.column_stack([rng.uniform(1.5, 4.5, 50), rng.uniform(0.0, 2.0, 50)])
    alpha = np.deg2rad(alpha_deg)
    alpha_r, v0 = release(p_r, target, alpha)
    ok = np.isfinite(v0)
    assert ok.sum() > 10
    v = v0[ok, None] * np.column_stack([np.cos(alpha_r[ok]), np.sin(alpha_r[ok])])
    # the parabola (3.21) passes through the target ...
    assert np.allclose(height_at(p_r[ok], v, target[ok, 0]), target[ok, 1], atol=1e-9)
    # ... and (3.20) arrives there descending at alpha
    t_hit = (target[ok, 0] - p_r[ok, 0]) / v[:, 0]
    vy_hit = v[:, 1] - G * t_hit
    assert np.allclose(np.arctan2(vy_hit, v[:, 0]), alpha, atol=1e-9)
    end = np.stack([flight(p, vv, np.array([th]))[0] for p, vv, th in zip(p_r[ok], v, t_hit)])
    assert np.allclose(end, target[ok], atol=1e-9)


def test_release_without_a_solution_is_nan():
    _, v0 = release([1.0, 1.0], [0.5, 1.0], np.deg2rad(-45))  # target behind the release point
    assert np.isnan(v0)
    # a target far below the release point cannot be reached arriving at only -35 deg
    _, v0 = release([0.0, 2.0], [1.5, 0.0], np.deg2rad(-35))
    assert np.isnan(v0)
    _, v0 = release([0.0, 2.0], [1.5, 0.0], np.deg2rad(-60))  # steeper: it can
    assert np.isfinite(v0)


def test_throw_polynomial_meets_its_boundary_conditions():
    y_r, yd_r, t_r, t_end = np.array([0.3, 0.5, 0.2]), np.array([2.0, -3.0, 4.0]), 0.4, 0.9
    t = np.array([0.0, t_r, t_end, t_end + 0.5])
    y, yd, ydd = throw_polynomial(y_r, yd_r, t_r, t_end, t)
    assert np.allclose(yd[0], 0) and np.allclose(ydd[0], 0)                 # from rest
    assert np.allclose(y[1], y_r) and np.allclose(yd[1], yd_r) and np.allclose(ydd[1], 0, atol=1e-9)
    assert np.allclose(yd[2], 0)                                             # stops at t_end
    assert np.allclose(y[3], y[2]) and np.allclose(yd[3], 0) and np.allclose(ydd[3], 0)
    assert np.allclose(y[0], start_of_throw(y_r, yd_r, t_r, t_end))         # (3.27)
    # velocity is the derivative of position, acceleration that of velocity
    ts = np.linspace(0.01, t_end - 0.01, 50)
    h = 1e-6
    yp, ydp, _ = throw_polynomial(y_r, yd_r, t_r, t_end, ts + h)
    ym, ydm, _ = throw_polynomial(y_r, yd_r, t_r, t_end, ts - h)
    _, yd_s, ydd_s = throw_polynomial(y_r, yd_r, t_r, t_end, ts)
    assert np.allclose((yp - ym) / (2 * h), yd_s, atol=1e-6) and np.allclose((ydp - ydm) / (2 * h), ydd_s, atol=1e-5)
    with pytest.raises(ValueError, match="t_r < t_end"):
        throw_polynomial(y_r, yd_r, 0.5, 0.5, t)


def test_timing_levels_the_holder():
    arm = Arm()
    y_r, yd_r = np.array([1.5, 1.0, 1.2]), np.array([2.0, 3.0, 5.0])
    t_r, tilt = throw_timing(y_r, yd_r, arm.holder_up)
    assert t_r > 0.15 and abs(tilt) < 1e-12
    assert np.sum(start_of_throw(y_r, yd_r, t_r, 2 * t_r)) == pytest.approx(arm.holder_up)
    # a release posture that is already level cannot have a positive t_r: the bound is taken, tilt remains
    t_r, tilt = throw_timing(np.array([0.5, 0.5, 0.5]), yd_r, arm.holder_up)
    assert t_r == pytest.approx(0.15) and abs(tilt) > 0.1


def test_release_solution_hits_the_target_within_limits():
    from dmptools.throwing.optimal_release import ALPHA_RANGE, solve_release

    arm = Arm()
    rng = np.random.default_rng(5)
    targets = np.column_stack([rng.uniform(1.5, 4.5, 30), rng.uniform(0.0, 2.0, 30)])
    r = solve_release(arm, targets)
    assert r.found.all()
    assert arm.within_limits(r.q).all()
    assert np.all((r.alpha >= ALPHA_RANGE[0] - 1e-12) & (r.alpha <= ALPHA_RANGE[1] + 1e-12))
    # the joint velocities move the ball with the release velocity, which flies into the target
    v = np.einsum("bij,bj->bi", arm.jacobian(r.q), r.qd)
    assert np.allclose(v, r.v0[:, None] * np.column_stack([np.cos(r.alpha_r), np.sin(r.alpha_r)]), atol=1e-9)
    assert np.allclose(height_at(arm.fk(r.q), v, targets[:, 0]), targets[:, 1], atol=1e-9)
    assert np.allclose(r.cost, ((r.qd / np.asarray(arm.qd_max)) ** 2).sum(1))


def test_release_is_as_good_as_a_scipy_multistart():
    """(3.24) is not convex; the grid-seeded batched solver finds the minimum that 30 random
    L-BFGS-B starts find."""
    from scipy.optimize import minimize

    from dmptools.throwing.optimal_release import ALPHA_RANGE, _evaluate, solve_release

    arm = Arm()
    rng = np.random.default_rng(0)
    targets = np.column_stack([rng.uniform(1.5, 4.5, 4), rng.uniform(0.0, 2.0, 4)])
    ours = solve_release(arm, targets).cost

    def f(x, tg):
        c = float(_evaluate(arm, x[None, :3], x[None, 3], tg[None])[0][0])
        return c if np.isfinite(c) else 1e6

    bounds = list(zip(arm.q_min, arm.q_max)) + [ALPHA_RANGE]
    for tg, c in zip(targets, ours):
        best = min(minimize(f, np.array([rng.uniform(lo, hi) for lo, hi in bounds]), args=(tg,), method="L-BFGS-B",
                            bounds=bounds).fun for _ in range(30))
        assert c <= best * (1 + 1e-3), (c, best)


def test_release_refuses_bad_targets():
    from dmptools.throwing.optimal_release import solve_release

    with pytest.raises(ValueError, match="targets"):
        solve_release(Arm(), np.array([[1.0, np.nan]]))
    with pytest.raises(ValueError, match="targets"):
        solve_release(Arm(), np.zeros((3, 3)))
    r = solve_release(Arm(), np.array([[-2.0, 0.5]]))  # behind the robot: no throw
    assert not r.found[0]
