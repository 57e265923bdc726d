"""Robot ball throwing (chapter 3): the arm, ball flight, throwing trajectories (3.20-3.27), and
the throwing dataset (``load_dataset``, as ``dmptools.digits.load_dataset`` reads digit datasets)."""

from dmptools.throwing.arm import Arm
from dmptools.throwing.ballistics import flight, height_at, release
from dmptools.throwing.dataset import ThrowingDataset, load_dataset
from dmptools.throwing.trajectory import start_of_throw, throw_polynomial, throw_timing

# throwing.gpr's GP models, named here to be read without scikit-learn
GP_MODELS = ("dissertation", "shared", "per-output")

__all__ = ["Arm", "GP_MODELS", "ThrowingDataset", "flight", "height_at", "load_dataset", "release", "start_of_throw",
           "throw_polynomial", "throw_timing"]
