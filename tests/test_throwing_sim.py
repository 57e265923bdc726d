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
    assert np.isfinite(res.miss)
    # released where the hand starts to slow down, near the planned release, with the planned velocity
    assert abs(res.t_release - t_r) < 0.03
    v_plan = arm.jacobian(th.q_r[0]) @ th.qd_r[0]
    assert np.linalg.norm(res.v_release - v_plan) < 0.1 * np.linalg.norm(v_plan)  # fastest slightly after t_r
    assert res.miss < 0.1 and abs(res.landing_x - 3.0) < 0.1  # the planned throw lands near its target
    with pytest.raises(ValueError, match="need t"):
        sim.throw(t, q[:, :2], qd, target=[3.0, 0.5])
    with pytest.raises(ValueError, match="finite"):
        sim.throw(t, np.full_like(q, np.nan), qd)


def test_planned_throws_land_near_their_targets():
    from dmptools.throwing.throws import generate_throws, target_grid

    arm = Arm()
    th = generate_throws(arm, target_grid(per_metre=3))
    sim = ThrowSimulator(arm)
    misses = []
    for j in range(0, len(th.targets), 3):
        t = np.arange(len(th.trajectories[j])) * 0.01
        q, qd, _ = throw_polynomial(th.q_r[j], th.qd_r[j], th.t_r[j], th.t_end[j], t)
        misses.append(sim.throw(t, q, qd, target=th.targets[j]).miss)
    assert np.median(misses) < 0.05 and np.max(misses) < 0.15


def _planned(arm, target=(3.0, 0.5)):
    from dmptools.throwing.throws import generate_throws

    th = generate_throws(arm, np.array([target]))
    t = np.arange(len(th.trajectories[0])) * 0.01
    q, qd, _ = throw_polynomial(th.q_r[0], th.qd_r[0], th.t_r[0], th.t_end[0], t)
    return th, t, q, qd


def test_plate_holder_releases_on_its_own_and_late():
    arm = Arm()
    th, t, q, qd = _planned(arm)
    res = ThrowSimulator(arm, holder="plate").throw(t, q, qd, target=[3.0, 0.5])
    assert res.released and not res.lost and res.t_release > 1.3 * th.t_r[0]  # later than planned (docs)
    with pytest.raises(ValueError, match="holder must be one of 'decelerate', 'contact', 'plate'"):
        ThrowSimulator(arm, holder="magnet")


def test_contact_holder_throws_as_planned():
    """The ball only rests in the holder, against its back rim, where the kinematics plan it: a
    planned throw releases at the plan's let-go and lands as near its target as the gripping holder's."""
    from dmptools.throwing.throws import generate_throws, target_grid

    arm = Arm()
    th = generate_throws(arm, target_grid(per_metre=3))
    contact, grip = ThrowSimulator(arm, holder="contact"), ThrowSimulator(arm)
    misses, late = [], []
    for j in range(0, len(th.targets), 3):
        t = np.arange(len(th.trajectories[j])) * 0.01
        q, qd, _ = throw_polynomial(th.q_r[j], th.qd_r[j], th.t_r[j], th.t_end[j], t)
        res = contact.throw(t, q, qd, target=th.targets[j])
        assert res.released and not res.lost
        misses.append((res.miss, grip.throw(t, q, qd, target=th.targets[j]).miss))
        late.append(res.t_release / th.t_r[j])
    m = np.array(misses)
    assert np.median(m[:, 0]) < 0.03 and np.max(m[:, 0]) < 0.1
    assert np.median(m[:, 0]) <= 1.5 * np.median(m[:, 1])
    assert 0.98 < np.median(late) < 1.1


def test_contact_holder_loses_a_ball_that_rolls_out():
    """A wrist that tips the open front of the holder down ever faster (the hand never slows down
    before the end, at 0.6 s) spills the ball: lost, before the let-go; the holder still opens at
    the let-go, while the dropped ball is in the air; a gripping holder keeps the ball."""
    arm = Arm()
    t = np.linspace(0.0, 0.6, 101)
    q = np.zeros((101, 3))
    q[:, 2] = arm.holder_up - 1.2 * (t / 0.6) ** 2  # the holder's opening turns forward and down
    qd = np.zeros_like(q)
    qd[:, 2] = -2.4 * t / 0.6**2
    sim = ThrowSimulator(arm, holder="contact")
    plate = sim.model.geom("plate").id
    touches = []  # whether the plate can touch the ball, at every step
    res = sim.throw(t, q, qd, target=[3.0, 0.5], on_step=lambda k: touches.append(bool(sim.model.geom_contype[plate])))
    assert res.lost and res.released and res.t_release < 0.5
    # steps count from the start of the 50 ms settle: the let-go comes just after 650
    assert all(touches[:640]) and not any(touches[660:]) and len(touches) > 700
    held = ThrowSimulator(arm).throw(t, q, qd, target=[3.0, 0.5])
    assert held.released and not held.lost and abs(held.t_release - 0.6) < 0.02  # let go where the hand stops


def test_closest_distance_to_the_target():
    path = np.array([[0.0, 1.0], [1.0, 1.0], [2.0, 0.0]])
    miss, landing = _closest(path, np.array([1.0, 1.5]))
    assert miss == pytest.approx(0.5)
    miss, landing = _closest(path, np.array([1.5, 0.5]))
    assert miss == pytest.approx(0.0, abs=1e-12) and landing == pytest.approx(1.5)


def test_a_dmp_encoded_throw_lands_like_its_plan():
    from dmptools.throwing.dataset import generate_dataset

    data = generate_dataset(per_metre=2)
    sim = ThrowSimulator(data.arm)
    for j in range(0, len(data), max(1, len(data) // 4)):
        res = sim.throw_dmp(data.dmp_params[j], data.spec, target=data.targets[j])
        assert res.released and res.miss < 0.15
    with pytest.raises(ValueError, match="67-vector"):
        sim.throw_dmp(data.dmp_params[0][:60], data.spec)
    bad = data.dmp_params[0].copy()
    bad[60] = -1.0
    with pytest.raises(ValueError, match="tau"):
        sim.throw_dmp(bad, data.spec)


def test_rendering_a_throw_offscreen(tmp_path):
    """Rendering runs in a subprocess with MUJOCO_GL=egl (it must be set before MuJoCo starts);
    skipped where no offscreen OpenGL backend exists. The simulation never needs it."""
    import os
    import subprocess
    import sys

    script = f"""
import numpy as np
from dmptools.throwing import Arm
from dmptools.throwing.throws import generate_throws
from dmptools.throwing.sim import ThrowSimulator
from dmptools.throwing.trajectory import throw_polynomial
from dmptools.throwing.render import render_throw
arm = Arm(); th = generate_throws(arm, np.array([[3.0, 0.5]]))
t = np.arange(len(th.trajectories[0])) * 0.01
q, qd, _ = throw_polynomial(th.q_r[0], th.qd_r[0], th.t_r[0], th.t_end[0], t)
try:
    render_throw(ThrowSimulator(arm), t, q, qd, {str(tmp_path / "throw.gif")!r}, size=(120, 160))
    render_throw(ThrowSimulator(arm), t, q, qd, {str(tmp_path / "frames")!r}, size=(120, 160))
except RuntimeError as e:
    print("UNAVAILABLE", e)
"""
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                       env={**os.environ, "MUJOCO_GL": "egl"})
    if "UNAVAILABLE" in r.stdout:
        pytest.skip("no offscreen OpenGL backend here")
    assert r.returncode == 0, r.stderr[-2000:]
    from PIL import Image

    gif = Image.open(tmp_path / "throw.gif")
    assert gif.size == (160, 120) and gif.n_frames > 5
    frames = sorted((tmp_path / "frames").glob("frame_*.png"))
    assert len(frames) >= gif.n_frames  # the GIF merges identical frames
    first, later = (np.asarray(Image.open(f).convert("L"), float) for f in (frames[0], frames[len(frames) // 2]))
    assert np.abs(first - later).mean() > 0.1  # the scene moves
