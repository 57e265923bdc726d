"""MuJoCo simulation of a throw: the arm of :mod:`dmptools.throwing.arm` with a ball holder on the
hand and a free ball resting in it (3.4).

The arm is driven kinematically: before every physics step its joint positions and velocities
are set from the joint trajectory (a DMP rollout or a planned throw), so it follows the plan
exactly. Three holders (``holder=``, :data:`HOLDERS`):

* ``"decelerate"`` (default): the ball is held in the holder while the hand speeds up and let go
  at the first step at which the hand's speed falls after reaching half its top speed, as 3.4
  describes the release ("once the hand motion starts slowing down"); from then on it is a free
  body under gravity, touching only the floor (the holder, like an opened gripper, no longer
  collides with it).
* ``"contact"``: the ball is not attached (3.4: "placed onto the holder, but was not firmly
  attached"): until that same let-go only the contact forces of the plate and its rim keep it, so
  a trajectory that jerks the hand, or turns the plate away, loses the ball before the throw
  (``ThrowResult.lost``); at the let-go the holder opens. The ball rests 0.5 mm from the back rim,
  at the point the arm's kinematics plan with, so planned throws land where the plan says
  (docs/throwing.md).
* ``"plate"``: contact forces alone, the holder never opens. With the plate that the 135 deg level
  condition of 3.26 implies (135 deg from the last link), the wrist's rotation keeps pressing the
  ball onto it after the hand slows down, and it leaves about 1.7 times later than planned.

The simulator reports the release state, the ball's flight and the shortest distance between the
ball's path and the target.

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
HOLDERS = ("decelerate", "contact", "plate")


def model_xml(arm: Arm, timestep: float = 0.001) -> str:
    """The MJCF model: floor, three hinge joints with capsule links, a holder (a plate with a low
    rim at the back, 0.5 mm behind the ball at rest, and at the sides; open towards the target)
    whose opening faces up when the joints sum to ``arm.holder_up``, and the ball in it."""
    l1, l2, l3 = arm.links
    r = BALL_RADIUS
    # the holder's opening, in the hand's frame (link along +z): up in the world at sum(q) = holder_up
    a = arm.holder_up
    nx, nz = math.sin(a), math.cos(a)  # rotating (0, 0, 1) about -y by -holder_up
    tilt = math.atan2(nx, nz)  # radians: the compiler reads angles in radians
    q0 = [0.0, 0.0, arm.holder_up]  # a posture with the holder level, for the ball's initial place
    ball = arm.fk(q0)
    rng = lambda i: f"{arm.q_min[i]} {arm.q_max[i]}"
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
            <geom name="rim_mx" type="box" pos="{-r - 0.0035} 0 {-r / 2}" size="0.003 {1.3 * r} {r / 2}"
                  rgba="0.2 0.4 0.8 1"/>
            <geom name="rim_py" type="box" pos="0 {1.3 * r} {-r / 2}" size="{1.3 * r} 0.003 {r / 2}"
                  rgba="0.2 0.4 0.8 1"/>
            <geom name="rim_my" type="box" pos="0 {-1.3 * r} {-r / 2}" size="{1.3 * r} 0.003 {r / 2}"
                  rgba="0.2 0.4 0.8 1"/>
          </body>
        </body>
      </body>
    </body>
    <body name="ball" pos="{ball[0]} 0 {ball[1]}">
      <freejoint name="ball"/>
      <geom name="ball" type="sphere" size="{r}" mass="{BALL_MASS}" rgba="0.9 0.3 0.1 1" contype="3" conaffinity="3"/>
    </body>
  </worldbody>
  <equality>
    <weld name="grip" body1="holder" body2="ball" active="false" relpose="0 0 0 1 0 0 0"
          solref="0.002 1"/>
  </equality>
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
    lost: bool = False         # holder "contact": the ball left the holder before the let-go


class ThrowSimulator:
    """Simulates throws of one arm; reuse it for many throws (the model is compiled once)."""

    def __init__(self, arm: Arm | None = None, timestep: float = 0.001, holder: str = "decelerate"):
        import mujoco

        if holder not in HOLDERS:
            raise ValueError(f"holder must be one of {', '.join(map(repr, HOLDERS))}, got {holder!r}")
        self.arm = arm or Arm()
        self.timestep = timestep
        self.holder = holder
        self._mj = mujoco
        self.model = mujoco.MjModel.from_xml_string(model_xml(self.arm, timestep))
        self.data = mujoco.MjData(self.model)
        self._arm_q = [self.model.joint(n).qposadr[0] for n in ("s2", "e1", "w1")]
        self._arm_v = [self.model.joint(n).dofadr[0] for n in ("s2", "e1", "w1")]
        self._ball_q = self.model.joint("ball").qposadr[0]
        self._ball_v = self.model.joint("ball").dofadr[0]
        self._ball_geom = self.model.geom("ball").id
        self._holder_geoms = {self.model.geom(n).id for n in ("plate", "rim_mx", "rim_py", "rim_my")}
        self._grip = self.model.equality("grip").id
        self._collides = {g: (int(self.model.geom_contype[g]), int(self.model.geom_conaffinity[g]))
                          for g in self._holder_geoms}

    def _holder_collides(self, on: bool) -> None:
        """Whether the holder touches the ball: an opened holder no longer does."""
        for g, (ct, ca) in self._collides.items():
            self.model.geom_contype[g], self.model.geom_conaffinity[g] = (ct, ca) if on else (0, 0)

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

    def throw_dmp(self, params, spec, target=None, **kwargs) -> ThrowResult:
        """Executes a throwing DMP (params (67,) of ``spec``, e.g. ``throwing.dataset.throw_spec()``):
        its rollout over tau, with the rollout's velocities, then at rest."""
        p = np.asarray(params, dtype=np.float64)
        if p.shape != (spec.n_params,) or spec.n_dims != 3:
            raise ValueError(f"params must be one {spec.n_params}-vector of a 3-joint DMP, got shape {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError("params hold NaN or inf")
        tau = p[spec.tau_index]
        if not tau > 0:
            raise ValueError(f"tau must be positive, got {tau}")
        n = int(round(tau / spec.dt)) + 1
        y, yd, _ = spec.rollout(p, max(n, 2), derivatives=True)
        return self.throw(np.arange(len(y)) * spec.dt, y, yd, target=target, **kwargs)

    def fly(self, p0, v0, duration: float) -> np.ndarray:
        """The ball alone, launched from p0 (2,) with velocity v0 (2,) away from the arm: its
        positions (n, 2) every time step until ``duration`` or until it reaches the floor."""
        mj, m, d = self._mj, self.model, self.data
        mj.mj_resetData(m, d)
        self._holder_collides(False)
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
              settle: float = 0.05, on_step=None) -> ThrowResult:
        """Executes the joint trajectory q, qd (n, 3) sampled at times t (n,) (linearly interpolated
        between samples, held after the last one). The ball starts resting in the holder; the
        arm first holds its start posture for ``settle`` seconds. With a ``target`` the flight
        ends once the ball is below the target's height, falling and moving away from it."""
        mj, m, d = self._mj, self.model, self.data
        t, q, qd = np.asarray(t, float), np.asarray(q, float), np.asarray(qd, float)
        if q.ndim != 2 or q.shape[1] != 3 or q.shape != qd.shape or len(t) != len(q) or len(t) < 2:
            raise ValueError(f"need t (n,), q and qd (n, 3) with n >= 2, got {t.shape}, {q.shape}, {qd.shape}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.diff(t) > 0)):
            raise ValueError("q and qd must be finite and t increasing")
        dt = self.timestep
        steps = int(round((settle + t[-1] - t[0] + flight_time) / dt))
        # the arm's schedule, every step: held at the start, then the trajectory, then at rest
        tk = np.arange(steps + 1) * dt - settle + t[0]
        qs = np.stack([np.interp(tk, t, q[:, j]) for j in range(3)], 1)
        vs = np.stack([np.interp(tk, t, qd[:, j]) for j in range(3)], 1)
        vs[(tk <= t[0]) | (tk > t[-1])] = 0.0
        let_go = steps + 1
        if self.holder != "plate":
            # the first step at which the hand is slower than before, once it has reached half its
            # top speed (a sampled trajectory's speed can wobble while the arm is still slow)
            speed = np.linalg.norm(np.einsum("kij,kj->ki", self.arm.jacobian(qs), vs), axis=1)
            slower = np.flatnonzero((tk[1:] > t[0]) & (speed[1:] < speed[:-1])
                                    & (speed[:-1] >= 0.5 * speed.max())) + 1
            let_go = int(slower[0]) if len(slower) else steps + 1
        mj.mj_resetData(m, d)
        d.qpos[self._arm_q] = q[0]
        self._place_ball(q[0])
        d.eq_active[self._grip] = self.holder == "decelerate"
        self._holder_collides(self.holder != "decelerate")
        mj.mj_forward(m, d)
        target = None if target is None else np.asarray(target, float)
        path = np.empty((steps + 1, 2))
        released, t_rel, p_rel, v_rel = False, math.nan, np.full(2, np.nan), np.full(2, np.nan)
        was_in_holder, free_steps, first_free, lost = False, 0, None, False
        bq, bv = self._ball_q, self._ball_v
        last_dist = math.inf
        for k in range(steps + 1):
            d.qpos[self._arm_q], d.qvel[self._arm_v] = qs[k], vs[k]
            if k == let_go:  # the holder opens, also after it has lost the ball
                d.eq_active[self._grip] = False
                self._holder_collides(False)
                if not released:
                    released, t_rel = True, float(tk[k])
                    p_rel, v_rel = d.qpos[[bq, bq + 2]].copy(), d.qvel[[bv, bv + 2]].copy()
            ball_x, ball_z = d.qpos[bq], d.qpos[bq + 2]
            path[k] = (ball_x, ball_z)
            if on_step is not None:  # e.g. rendering; sees the state about to be stepped
                mj.mj_forward(m, d)
                on_step(k)
            if self.holder != "decelerate" and not released:  # has the ball left the plate?
                mj.mj_forward(m, d)
                contact = self._holder_contact()
                was_in_holder |= contact
                free_steps = 0 if contact else free_steps + 1
                if free_steps == 1:
                    first_free = (float(tk[k]), d.qpos[[bq, bq + 2]].copy(), d.qvel[[bv, bv + 2]].copy())
                if was_in_holder and tk[k] > t[0] and free_steps * dt >= 0.01:
                    released, lost = True, self.holder == "contact"
                    t_rel, p_rel, v_rel = first_free
            if ball_z < BALL_RADIUS * 0.5:
                path = path[: k + 1]
                break
            if released and target is not None:
                dist = math.hypot(ball_x - target[0], ball_z - target[1])
                if ball_z < target[1] and d.qvel[bv + 2] < 0 and dist > last_dist:
                    path = path[: k + 1]
                    break
                last_dist = dist
            mj.mj_step(m, d)
        miss, landing = math.inf, math.nan
        if target is not None:
            miss, landing = _closest(path, target)
        return ThrowResult(released, t_rel, p_rel, v_rel, path, miss, landing, lost)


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
