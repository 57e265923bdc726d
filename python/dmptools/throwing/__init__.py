"""Robot ball throwing (chapter 3): the arm, ball flight, throwing trajectories (3.20-3.27)."""

from dmptools.throwing.arm import Arm
from dmptools.throwing.ballistics import flight, height_at, release
from dmptools.throwing.trajectory import start_of_throw, throw_polynomial, throw_timing

__all__ = ["Arm", "flight", "height_at", "release", "start_of_throw", "throw_polynomial", "throw_timing"]
