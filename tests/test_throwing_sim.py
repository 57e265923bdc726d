"""The MuJoCo throwing model: free flight against the ballistic model, the arm follows its plan."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from dmptools.throwing import Arm, flight  # noqa: E402
from dmptools.throwing.sim import ThrowSimulator, _closest  # noqa: E402
from dmptools.throwing.trajectory import throw_polynomial  # noqa: E402


def test_free_flight_agrees_with_the_ballistic_model():
    p0, v0 = np.array([2.0, 1.2]), np.array([3.0, 2.5])
    fine, finer = ThrowSimulator(timestep=0.001), ThrowSimulator(timestep=0.0005)
    a = fine.fly(p0, v0, 0.8)
    b = finer.fly(p0, v0, 0.8)
    ref = flight(p0, v0, np.arange(len(a)) * 0.001)
    assert np.abs(a - ref).max() < 0.003  # a few millimetres (RK4, no drag)
    assert np.abs(a[-1] - b[2 * (len(a) - 1)]).max() < 0.003  # halving the step changes less than that


def test_the_arm_follows_its_joint_trajectory_and_the_ball_leaves():
    arm = Arm()
    sim = ThrowSimulator(arm)
    from dmptools.throwing.throws import generate_throws

    th = generate_throws(arm, np.array([[3.0, 0.5]]))
    t_r = float(th.t_r[0])
    t = np.arange(len(th.trajectories[0])) * 0.01
    q, qd, _ = throw_polynomial(th.q_r[0], th.qd_r[0], t_r, 2 * t_r, t)
    res = sim.throw(t, q, qd, target=[3.0, 0.5], flight_time=1.5)
    assert res.released and t[0] < res.t_release < 1.5
    settle = int(round(0.05 / sim.timestep))
    # before release the ball rides in the holder, at the arm's planned ball position
    k = settle + int(0.5 * t_r / sim.timestep)
    planned = arm.fk(np.array([np.interp(0.5 * t_r, t, q[:, j]) for j in range(3)]))
    assert np.linalg.norm(res.ball_path[k] - planned) < 0.02
    assert np.isfinite(res.miss) and res.ball_path[-1, 1] < 0.05  # it flies and comes down
    with pytest.raises(ValueError, match="need t"):
        sim.throw(t, q[:, :2], qd, target=[3.0, 0.5])


def test_closest_distance_to_the_target():
    path = np.array([[0.0, 1.0], [1.0, 1.0], [2.0, 0.0]])
    miss, landing = _closest(path, np.array([1.0, 1.5]))
    assert miss == pytest.approx(0.5)
    miss, landing = _closest(path, np.array([1.5, 0.5]))
    assert miss == pytest.approx(0.0, abs=1e-12) and landing == pytest.approx(1.5)
