"""The planar throwing arm (3.4): three pitch joints of a Mitsubishi PA-10 (S2, E1, W1) in the
sagittal plane, with a ball holder on the hand.

Frame: the robot base on the floor at the origin, x forward (towards the target), y up; targets
(d, h) are given in it. Joint angles are measured from the vertical, positive leaning *back*
(away from the target), each relative to the previous link, so the absolute angle of link k is
phi_k = q_1 + ... + q_k and

    p(q) = shoulder + sum_k l_k [-sin(phi_k), cos(phi_k)].

``p`` is the centre of the ball resting in the holder. A forward throw turns the joints towards
negative angles. The holder is mounted so that its opening faces straight up when
q_1 + q_2 + q_3 = 3 pi / 4 (135 deg, 3.26): the hand cocked back and down, the start of a throw.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

DEG = math.pi / 180
QD_SCALE = 2.265  # joint velocity limits over the PA-10's (docs/throwing.md: calibrated to 9,824 throws)


@dataclass(frozen=True)
class Arm:
    """Geometry and limits; defaults and their sources in docs/throwing.md.

    shoulder_height: S2 above the floor (PA-10: 0.317 m); links: S2-E1 0.45 m, E1-W1 0.48 m
    (PA-10), W1 to the ball centre 0.15 m (flange 0.07 m plus the holder). Position limits of the
    PA-10's S2, E1, W1; velocity limits 2.32 times the PA-10's 1, 2 and 2 pi rad/s, calibrated so
    that the grid of 3.4.1 keeps about the dissertation's 9,824 throws (with the quoted limits almost
    no target of the grid is reachable; docs/throwing.md gives the sweep).
    """

    shoulder_height: float = 0.317
    links: tuple[float, float, float] = (0.45, 0.48, 0.15)
    q_min: tuple[float, float, float] = (-94 * DEG, -137 * DEG, -165 * DEG)
    q_max: tuple[float, float, float] = (94 * DEG, 137 * DEG, 165 * DEG)
    qd_max: tuple[float, float, float] = (QD_SCALE * 1.0, QD_SCALE * 2.0, QD_SCALE * 2 * math.pi)
    holder_up: float = 3 * math.pi / 4  # sum of the joint angles with the holder's opening up

    def __post_init__(self):
        def number(v) -> bool:
            return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

        for name in ("shoulder_height", "holder_up"):
            if not number(getattr(self, name)):
                raise ValueError(f"{name} must be a finite number, got {getattr(self, name)!r}")
        for name in ("links", "q_min", "q_max", "qd_max"):
            v = getattr(self, name)
            if not isinstance(v, (tuple, list)) or len(v) != 3 or not all(number(x) for x in v):
                raise ValueError(f"{name} must be three finite numbers (S2, E1, W1), got {v!r}")
        if len(self.links) != 3 or min(self.links) <= 0:
            raise ValueError(f"links must be three positive lengths, got {self.links}")
        if any(lo >= hi for lo, hi in zip(self.q_min, self.q_max)):
            raise ValueError("every q_min must be below its q_max")
        if min(self.qd_max) <= 0:
            raise ValueError(f"qd_max must be positive, got {self.qd_max}")

    @staticmethod
    def from_dict(d) -> "Arm":
        """The arm a dataset's manifest records (every field, lists for the triples), checked."""
        names = [f.name for f in dataclasses.fields(Arm)]
        if not isinstance(d, dict):
            raise ValueError(f"the arm must be a JSON object of {', '.join(names)}, got {type(d).__name__}")
        unknown, missing = sorted(set(d) - set(names)), [n for n in names if n not in d]
        if unknown or missing:
            raise ValueError(f"the arm has {'unknown fields ' + ', '.join(unknown) if unknown else ''}"
                             f"{'; ' if unknown and missing else ''}{'no ' + ', '.join(missing) if missing else ''}")
        return Arm(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})

    @property
    def reach(self) -> float:
        return float(sum(self.links))

    def joints(self, q) -> np.ndarray:
        """Positions of S2, E1, W1 and the ball (..., 4, 2) for joint angles q (..., 3)."""
        q = _angles(q)
        phi = np.cumsum(q, axis=-1)
        steps = np.asarray(self.links) * np.stack([-np.sin(phi), np.cos(phi)], -1).swapaxes(-1, -2)  # (..., 2, 3)
        pts = np.cumsum(steps.swapaxes(-1, -2), axis=-2)  # (..., 3, 2)
        base = np.broadcast_to(np.array([0.0, self.shoulder_height]), pts.shape[:-2] + (1, 2))
        return np.concatenate([base, base + pts], axis=-2)

    def fk(self, q) -> np.ndarray:
        """Ball position p (..., 2) for joint angles q (..., 3)."""
        phi = np.cumsum(_angles(q), axis=-1)
        links = np.asarray(self.links)
        return np.stack([-(links * np.sin(phi)).sum(-1), self.shoulder_height + (links * np.cos(phi)).sum(-1)], -1)

    def jacobian(self, q) -> np.ndarray:
        """dp/dq (..., 2, 3): column j sums the links from joint j outwards."""
        q = _angles(q)
        phi = np.cumsum(q, axis=-1)
        links = np.asarray(self.links)
        dx = -links * np.cos(phi)  # d p_x / d phi_k
        dy = -links * np.sin(phi)  # d p_y / d phi_k
        # joint j moves every link k >= j: reverse cumulative sums
        jx = np.flip(np.cumsum(np.flip(dx, -1), -1), -1)
        jy = np.flip(np.cumsum(np.flip(dy, -1), -1), -1)
        return np.stack([jx, jy], axis=-2)

    def within_limits(self, q, qd=None) -> np.ndarray:
        """Whether q (..., 3) (and qd) respect the position (and velocity) limits, (...,) bool."""
        q = _angles(q)
        ok = np.all((q >= np.asarray(self.q_min)) & (q <= np.asarray(self.q_max)), axis=-1)
        if qd is not None:
            ok &= np.all(np.abs(np.asarray(qd)) <= np.asarray(self.qd_max), axis=-1)
        return ok

    def above_floor(self, q, clearance: float = 0.0) -> np.ndarray:
        """Whether every joint and the ball stay ``clearance`` m above the floor, (...,) bool."""
        return np.all(self.joints(q)[..., 1:, 1] >= clearance, axis=-1)


def _angles(q) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (3,):
        raise ValueError(f"joint angles must have shape (..., 3), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError("joint angles hold NaN or inf")
    return q
