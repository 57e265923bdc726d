"""``dmptools throw-rl``: learning robot ball throws in DMP, PCA and autoencoder spaces
(arguments only; the work is in dmptools.throwing)."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import typer

app = typer.Typer(help="Robot ball throwing (chapter 3): latent spaces, reinforcement learning, GPR.",
                  no_args_is_help=True)


@contextmanager
def _errors_as_messages():
    """A user-facing error (bad file, bad folder, bad value) as one line and exit code 1."""
    try:
        yield
    except (ValueError, OSError) as e:
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(1) from e


@app.command("latent")
def latent(
    data: Path = typer.Option(..., "--data", help="Throwing dataset from `dmptools gen-data throwing`."),
    out: Path = typer.Option(..., "--out", help="Folder for latent.md/json/csv/png and the fitted spaces."),
    epochs: int = typer.Option(500, "--epochs", min=1, help="Maximum autoencoder epochs."),
    patience: int = typer.Option(50, "--patience", min=1, help="Stop when validation stalls this long."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the autoencoders' initialisation and shuffling."),
) -> None:
    """Autoencoder (tanh and linear) and PCA latent spaces; Table 3.1 and Fig. 3.7."""
    from dmptools.throwing.experiments import NAMES, latent_experiment

    with _errors_as_messages():
        result = latent_experiment(data, out, epochs=epochs, patience=patience, seed=seed, progress=typer.echo)
    for k, v in result["table_3_1"].items():
        typer.echo(f"{NAMES[k]}: {v['mean_rad']:.4f} ± {v['std_rad']:.4f} rad "
                   f"(dissertation {v['published'][0]:.4f} ± {v['published'][1]:.4f})")
    typer.echo(f"wrote {out}")


@app.command("gpr")
def gpr(
    latent: Path = typer.Option(..., "--latent", help="Folder written by `dmptools throw-rl latent`."),
    out: Path = typer.Option(..., "--out", help="Folder for gpr.md/json/csv/png."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the GPR optimiser restarts."),
) -> None:
    """GPR from target to parameters in the DMP, AE and PCA spaces; Table 3.2 and Fig. 3.13."""
    from dmptools.throwing.experiments import GPR_NAMES, gpr_table_experiment

    with _errors_as_messages():
        table = gpr_table_experiment(latent, out, seed=seed, progress=lambda k: typer.echo(f"done: {GPR_NAMES[k]}"))
    for k, v in table.items():
        typer.echo(f"{GPR_NAMES[k]}: {v['mean_m']:.3f} ± {v['std_m']:.3f} m "
                   f"(dissertation {v['published'][0]:.3f} ± {v['published'][1]:.3f})")
    typer.echo(f"wrote {out}")


@app.command("rl")
def rl(
    data: Path = typer.Option(..., "--data", help="Throwing dataset (the initial throw and the spaces' spread)."),
    latent: Path = typer.Option(..., "--latent", help="Folder written by `dmptools throw-rl latent`."),
    out: Path = typer.Option(..., "--out", help="Folder for rl.md/json/csv/png."),
    runs: int = typer.Option(15, "--runs", min=1, help="Sessions per target and space."),
    max_rollouts: int = typer.Option(100, "--max-rollouts", min=1, help="Rollouts per session at most."),
    jobs: int = typer.Option(2, "--jobs", min=1, help="Worker processes (one thread each)."),
) -> None:
    """Reward-weighted policy learning in the DMP, PCA and AE spaces; Figs. 3.9 and 3.10."""
    from dmptools.cli.progress import count_progress
    from dmptools.throwing.experiments import RL_NAMES, rl_experiment

    with _errors_as_messages(), count_progress("RL sessions") as progress:
        summary = rl_experiment(data, latent, out, runs=runs, max_rollouts=max_rollouts, jobs=jobs, progress=progress)
    for k, v in summary.items():
        typer.echo(f"{RL_NAMES[k]}: {v['rollouts_to_first_hit_mean']:.1f} ± {v['std']:.1f} rollouts to the first hit "
                   f"({100 * v['hit_share']:.0f} % of sessions hit)")
    typer.echo(f"wrote {out}")


@app.command("augment")
def augment(
    data: Path = typer.Option(..., "--data", help="Throwing dataset (its arm)."),
    latent: Path = typer.Option(..., "--latent", help="Folder written by `dmptools throw-rl latent`."),
    out: Path = typer.Option(..., "--out", help="Folder for aug.md/json/csv/png."),
    repetitions: int = typer.Option(20, "--repetitions", min=1, help="Repetitions per space."),
    additions: int = typer.Option(50, "--additions", min=1, help="Random targets added per repetition."),
    jobs: int = typer.Option(2, "--jobs", min=1, help="Worker processes (one thread each)."),
) -> None:
    """Incremental dataset augmentation for GPR (Algorithm 3.1) in the three spaces; Fig. 3.14."""
    from dmptools.cli.progress import count_progress
    from dmptools.throwing.experiments import RL_NAMES, augmentation_experiment

    with _errors_as_messages(), count_progress("augmentation runs") as progress:
        summary = augmentation_experiment(data, latent, out, repetitions, additions, jobs, progress=progress)
    for k, v in summary.items():
        typer.echo(f"{RL_NAMES[k]}: mean miss {v['first_10_mean_m']:.3f} m over the first 10 added throws, "
                   f"{v['last_mean_m']:.3f} m over the last {v['last_n']}")
    typer.echo(f"wrote {out}")
