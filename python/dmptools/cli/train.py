"""``dmptools train``: train an image-to-motion network (arguments only; the work is in dmptools.training)."""

from __future__ import annotations

from pathlib import Path

import typer

from dmptools.cli.paths import out_path
from dmptools.nets import NAMES
from dmptools.training.config import TrainConfig


def train(
    data: Path = typer.Option(None, "--data", help="Dataset file (.npz) from `dmptools gen-data`."),
    model: str = typer.Option(None, "--model", help=f"Network: {', '.join(NAMES)}."),
    head: str = typer.Option(TrainConfig.head, "--head",
                             help="Output: dmp (55 DMP parameters) or aldmp (56 normalized AL-DMP)."),
    loss: str = typer.Option(None, "--loss", help="parameter, trajectory (dmp head) or path (aldmp head); "
                             "default: trajectory / path."),
    epochs: int = typer.Option(TrainConfig.epochs, "--epochs", min=1, help="Maximum epochs, pretraining included."),
    pretrain_epochs: int = typer.Option(TrainConfig.pretrain_epochs, "--pretrain-epochs", min=0,
                                        help="The first K epochs use the parameter loss (2.5.2)."),
    out: Path = typer.Option(..., "--out", parser=out_path,
                             help="Run directory to write (config, metrics, checkpoints, loss.png)."),
    resume: bool = typer.Option(False, "--resume", help="Continue the run in --out from its last.pt."),
    lr: float = typer.Option(TrainConfig.lr, "--lr", help="Adam learning rate."),
    batch_size: int = typer.Option(TrainConfig.batch_size, "--batch-size", min=1,
                                   help="Batch size (global under torchrun)."),
    reset_every: int = typer.Option(TrainConfig.reset_every, "--reset-every", min=1,
                                    help="Reset the optimizer state every N epochs."),
    patience: int = typer.Option(TrainConfig.patience, "--patience", min=1,
                                 help="Stop when the best validation loss is N epochs old."),
    conv_init: str = typer.Option(TrainConfig.conv_init, "--conv-init",
                                  help="random, or classifier: start the convolutions from a digit classifier "
                                  "trained on the training images."),
    freeze_conv: bool = typer.Option(TrainConfig.freeze_conv, "--freeze-conv",
                                     help="Keep the classifier's convolutions fixed."),
    max_fit_error: float = typer.Option(TrainConfig.max_fit_error, "--max-fit-error",
                                        help="AL-DMP head: leave out samples whose stored fit error exceeds "
                                        "this (px)."),
    parameter_space: str = typer.Option(TrainConfig.parameter_space, "--parameter-space",
                                        help="Parameter loss on standardised (default) or raw values."),
    target_frame: str = typer.Option(TrainConfig.target_frame, "--target-frame",
                                     help="Datasets with a background: digit (targets in the pasted digit's own "
                                     "frame, wherever it lies: the dissertation's task) or image (where the digit "
                                     "lies in the background)."),
    seed: int = typer.Option(TrainConfig.seed, "--seed", min=0,
                             help="Random seed: the same seed gives the same run."),
    device: str = typer.Option(TrainConfig.device, "--device", help="auto (CUDA when present), cpu or cuda[:N]."),
    threads: int = typer.Option(TrainConfig.threads, "--threads", min=0, help="CPU threads (0: torch's default)."),
) -> None:
    """Train IMEDNet, CIMEDNet, CIMEDNet+ or VIMEDNet to map digit images to DMPs or normalized AL-DMPs."""
    from dmptools.cli.progress import epoch_progress
    from dmptools.training import train as run_training

    config = None
    if not resume or data is not None or model is not None:
        if data is None or model is None:
            raise typer.BadParameter("--data and --model are needed (only --resume --out RUN can omit them)")
        try:
            config = TrainConfig(data=str(data), model=model, head=head, loss=loss, epochs=epochs,
                                 pretrain_epochs=pretrain_epochs, lr=lr, batch_size=batch_size,
                                 reset_every=reset_every, patience=patience, seed=seed, conv_init=conv_init,
                                 freeze_conv=freeze_conv, max_fit_error=max_fit_error,
                                 parameter_space=parameter_space, target_frame=target_frame, device=device,
                                 threads=threads)
        except ValueError as e:
            raise typer.BadParameter(str(e)) from e
    try:
        with epoch_progress() as progress:
            summary = run_training(config, out, resume=resume, progress=progress, log=typer.echo)
    except (ValueError, OSError) as e:  # RunError, DatasetError, CheckpointError among them
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(1) from e
    if summary["rank"] == 0:
        typer.echo(f"{out}: {summary['epochs_run']} epochs ({summary['stopped']}); best epoch {summary['best_epoch']}, "
                   f"validation loss {summary['best_val_loss']:.4g}, error {summary['best_val_error_px']:.3f} px")
