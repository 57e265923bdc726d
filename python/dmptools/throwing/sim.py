"""MuJoCo simulation of a throw: the arm of :mod:`dmptools.throwing.arm` with a ball holder on the
hand and a free ball resting in it (3.4). Work in progress (issue 8): the ball flight is checked
against the ballistic model, but with this holder the ball leaves later than the kinematic plan's
release time (the fast wrist rotation presses it onto the plate); see docs/throwing.md.

The arm is driven kinematically: before every physics step its joint positions and velocities
are set from the joint trajectory (a DMP rollout or a planned throw), so it follows the plan
exactly, and the ball, a free body, is moved only by gravity and its contacts with the holder. It
leaves the holder by itself once the hand decelerates. The simulator reports the release state,
the ball's flight and the shortest distance between the ball's path and the target.

World frame: MuJoCo's x is the base frame's x (towards the target), MuJoCo's z its y (up).
The hinge axes point along -y, so a positive angle leans the arm back, as in ``Arm``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dmptools.throwing.arm import Arm

BALL_RADIUS = 0.03
BALL_MASS = 0.06


def model_xml(arm: Arm, timestep: float = 0.001) -> str:
    """The MJCF model: floor, three hinge joints with capsule links, a holder (a plate with a low
    rim at the back and the sides, open towards the target) whose opening faces up when the
    joints sum to ``arm.holder_up``, and the ball in it."""
    l1, l2, l3 = arm.links
    r = BALL_RADIUS
    # the holder's opening, in the hand's frame (link along +z): up in the world at sum(q) = holder_up
    a = arm.holder_up
    nx, nz = math.sin(a), math.cos(a)  # rotating (0, 0, 1) about -y by -holder_up
    tilt = math.atan2(nx, nz)  # radians: the compiler reads angles in radians
    q0 = [0.0, 0.0, arm.holder_up]  # a posture with the holder level, for the ball's initial place
    ball = arm.fk(q0)
    rng = lambda i: f"{arm.q_min[i]} {arm.q_max[i]}"  # noqa: E731
    return f"""<mujoco model="dmptools-throwing-arm">
  <compiler angle="radian"/>
  <option timestep="{timestep}" gravity="0 0 -9.81" integrator="RK4" density="0" viscosity="0"/>
  <default>
    <joint type="hinge" axis="0 -1 0" limited="true" damping="0"/>
    <geom condim="3" friction="0.6 0.005 0.0001" solref="0.004 1" solimp="0.95 0.99 0.001"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="20 5 0.1" rgba="0.85 0.85 0.85 1" contype="2" conaffinity="2"/>
    <light pos="1 -4 4" dir="0 1 -1"/>
    <body name="upper_arm" pos="0 0 {arm.shoulder_height}">
      <joint name="s2" range="{rng(0)}"/>
      <geom type="capsule" fromto="0 0 0 0 0 {l1}" size="0.045" rgba="0.9 0.9 0.95 1" contype="0" conaffinity="0"/>
      <body name="forearm" pos="0 0 {l1}">
        <joint name="e1" range="{rng(1)}"/>
        <geom type="capsule" fromto="0 0 0 0 0 {l2}" size="0.04" rgba="0.9 0.9 0.95 1" contype="0" conaffinity="0"/>
        <body name="hand" pos="0 0 {l2}">
          <joint name="w1" range="{rng(2)}"/>
          <geom type="capsule" fromto="0 0 0 0 0 {max(l3 - 2 * r, 0.01)}" size="0.03" rgba="0.3 0.3 0.35 1"
                contype="0" conaffinity="0"/>
          <body name="holder" pos="0 0 {l3}" euler="0 {tilt} 0">
            <geom name="plate" type="box" pos="0 0 {-r - 0.004}" size="{1.3 * r} {1.3 * r} 0.004" rgba="0.2 0.4 0.8 1"/>
            <geom name="rim_mx" type="box" pos="{-1.3 * r} 0 {-r / 2}" size="0.003 {1.3 * r} {r / 2}" rgba="0.2 0.4 0.8 1"/>
            <geom name="rim_py" type="box" pos="0 {1.3 * r} {-r / 2}" size="{1.3 * r} 0.003 {r / 2}" rgba="0.2 0.4 0.8 1"/>
            <geom name="rim_my" type="box" pos="0 {-1.3 * r} {-r / 2}" size="{1.3 * r} 0.003 {r / 2}" rgba="0.2 0.4 0.8 1"/>
          </body>
        </body>
      </body>
    </body>
    <body name="ball" pos="{ball[0]} 0 {ball[1]}">
      <freejoint name="ball"/>
      <geom name="ball" type="sphere" size="{r}" mass="{BALL_MASS}" rgba="0.9 0.3 0.1 1" contype="3" conaffinity="3"/>
    </body>
  </worldbody>
</mujoco>
"""


@dataclass
class ThrowResult:
    """A simulated throw. Positions in the base frame (x, height), metres; times in seconds."""

    released: bool
    t_release: float
    p_release: np.ndarray      # (2,) ball position at release
    v_release: np.ndarray      # (2,) ball velocity at release
    ball_path: np.ndarray      # (n, 2) ball positions, every step from the start
    miss: float                # shortest distance between the ball's path and the target, m (inf: none)
    landing_x: float           # where the ball comes down to the target's height (nan: never)


class ThrowSimulator:
    """Simulates throws of one arm; reuse it for many throws (the model is compiled once)."""

    def __init__(self, arm: Arm | None = None, timestep: float = 0.001):
        import mujoco

        self.arm = arm or Arm()
        self.timestep = timestep
        self._mj = mujoco
        self.model = mujoco.MjModel.from_xml_string(model_xml(self.arm, timestep))
        self.data = mujoco.MjData(self.model)
        self._arm_q = [self.model.joint(n).qposadr[0] for n in ("s2", "e1", "w1")]
        self._arm_v = [self.model.joint(n).dofadr[0] for n in ("s2", "e1", "w1")]
        self._ball_q = self.model.joint("ball").qposadr[0]
        self._ball_v = self.model.joint("ball").dofadr[0]
        self._ball_geom = self.model.geom("ball").id
        self._holder_geoms = {self.model.geom(n).id for n in ("plate", "rim_mx", "rim_py", "rim_my")}

    def _holder_contact(self) -> bool:
        d = self.data
        for i in range(d.ncon):
            c = d.contact[i]
            pair = {int(c.geom1), int(c.geom2)}
            if self._ball_geom in pair and pair & self._holder_geoms:
                return True
        return False

    def _place_ball(self, q0: np.ndarray) -> None:
        """The ball at rest in the holder of the posture q0."""
        p = self.arm.fk(q0)
        self.data.qpos[self._ball_q : self._ball_q + 7] = [p[0], 0.0, p[1], 1.0, 0.0, 0.0, 0.0]
        self.data.qvel[self._ball_v : self._ball_v + 6] = 0.0

    def fly(self, p0, v0, duration: float) -> np.ndarray:
        """The ball alone, launched from p0 (2,) with velocity v0 (2,) away from the arm: its
        positions (n, 2) every time step until ``duration`` or until it reaches the floor."""
        mj, m, d = self._mj, self.model, self.data
        mj.mj_resetData(m, d)
        d.qpos[self._ball_q : self._ball_q + 7] = [p0[0], 0.0, p0[1], 1.0, 0.0, 0.0, 0.0]
        d.qvel[self._ball_v : self._ball_v + 6] = [v0[0], 0.0, v0[1], 0.0, 0.0, 0.0]
        mj.mj_forward(m, d)
        out = []
        for _ in range(int(round(duration / self.timestep)) + 1):
            ball = d.qpos[self._ball_q : self._ball_q + 3]
            out.append((ball[0], ball[2]))
            if ball[2] < BALL_RADIUS:
                break
            mj.mj_step(m, d)
        return np.asarray(out)

    def throw(self, t: np.ndarray, q: np.ndarray, qd: np.ndarray, target=None, flight_time: float = 3.0,
              settle: float = 0.05) -> ThrowResult:
        """Executes the joint trajectory q, qd (n, 3) sampled at times t (n,) (linearly interpolated
        between samples, held after the last one). The ball starts resting in the holder; the
        arm first holds its start posture for ``settle`` seconds."""
        mj, m, d = self._mj, self.model, self.data
        t, q, qd = np.asarray(t, float), np.asarray(q, float), np.asarray(qd, float)
        if q.ndim != 2 or q.shape[1] != 3 or q.shape != qd.shape or len(t) != len(q):
            raise ValueError(f"need t (n,), q and qd (n, 3), got {t.shape}, {q.shape}, {qd.shape}")
        mj.mj_resetData(m, d)
        d.qpos[self._arm_q] = q[0]
        self._place_ball(q[0])
        mj.mj_forward(m, d)
        steps = int(round((settle + t[-1] - t[0] + flight_time) / self.timestep))
        path = np.empty((steps + 1, 2))
        released, t_rel, p_rel, v_rel = False, math.nan, np.full(2, np.nan), np.full(2, np.nan)
        was_in_holder, free_steps = False, 0
        for k in range(steps + 1):
            tk = k * self.timestep - settle + t[0]
            if tk <= t[0]:
                qk, vk = q[0], np.zeros(3)
            else:
                qk = np.array([np.interp(tk, t, q[:, j]) for j in range(3)])
                vk = np.array([np.interp(tk, t, qd[:, j]) for j in range(3)]) if tk <= t[-1] else np.zeros(3)
            d.qpos[self._arm_q], d.qvel[self._arm_v] = qk, vk
            mj.mj_forward(m, d)
            ball = d.qpos[self._ball_q : self._ball_q + 3]
            path[k] = (ball[0], ball[2])
            if not released:
                contact = self._holder_contact()
                was_in_holder |= contact
                free_steps = 0 if contact else free_steps + 1
                if was_in_holder and tk > t[0] and free_steps * self.timestep >= 0.01:
                    released = True
                    back = free_steps - 1  # the first free step
                    t_rel = tk - back * self.timestep
                    p_rel, v_rel = self._released_at.copy(), self._released_v.copy()
                if free_steps == 1:
                    self._released_at = np.array([ball[0], ball[2]])
                    v = d.qvel[self._ball_v : self._ball_v + 3]
                    self._released_v = np.array([v[0], v[2]])
            if ball[2] < BALL_RADIUS * 0.5:
                path = path[: k + 1]
                break
            mj.mj_step(m, d)
        miss, landing = math.inf, math.nan
        if target is not None:
            miss, landing = _closest(path, np.asarray(target, float))
        return ThrowResult(released, t_rel, p_rel, v_rel, path, miss, landing)


def _closest(path: np.ndarray, target: np.ndarray) -> tuple[float, float]:
    """Shortest distance between the polyline ``path`` and ``target``, and where the path comes
    down through the target's height (nan if it never does)."""
    a, b = path[:-1], path[1:]
    ab = b - a
    s = np.clip(np.einsum("ij,ij->i", target - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-30), 0, 1)
    miss = float(np.min(np.linalg.norm(a + s[:, None] * ab - target, axis=1))) if len(a) else math.inf
    down = np.flatnonzero((a[:, 1] >= target[1]) & (b[:, 1] < target[1]) & (ab[:, 1] < 0))
    landing = math.nan
    if len(down):
        i = down[-1]
        f = (a[i, 1] - target[1]) / (a[i, 1] - b[i, 1])
        landing = float(a[i, 0] + f * ab[i, 0])
    return miss, landing
