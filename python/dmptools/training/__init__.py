"""Training image-to-motion networks (2.5.2): options, data, losses, the loop, checkpoints, runs.

``train(TrainConfig(...), out)`` writes a run directory; ``load_run(out)`` reads it back for
prediction. docs/training.md describes the run layout and the checkpoint format.
"""

from dmptools.training.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from dmptools.training.config import LOSSES, TrainConfig
from dmptools.training.data import Split, TrainingData, translate_params
from dmptools.training.loop import train
from dmptools.training.rundir import METRICS, RunError
from dmptools.training.run import Run, load_run

__all__ = ["CheckpointError", "LOSSES", "METRICS", "Run", "RunError", "Split", "TrainConfig", "TrainingData",
           "load_checkpoint", "load_run", "save_checkpoint", "train", "translate_params"]
