"""``dmptools throw-rl``: learning robot ball throws in DMP, PCA and autoencoder spaces
(arguments only; the work is in dmptools.experiments.throwing, the defaults in
dmptools.experiments.configs)."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import typer

from dmptools.cli.paths import out_path, point
from dmptools.experiments.configs import GPR, RL, Augment, Latent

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


def _show(lines: list[str], out: Path) -> None:
    typer.echo("\n".join(lines))
    typer.echo(f"wrote {out}")


@app.command("latent")
def latent(
    data: Path = typer.Option(..., "--data", help="Throwing dataset from `dmptools gen-data throwing`."),
    out: Path = typer.Option(..., "--out", parser=out_path,
                             help="Folder for latent.md/json/csv/png and the fitted spaces."),
    epochs: int = typer.Option(Latent.epochs, "--epochs", min=1, help="Maximum autoencoder epochs."),
    patience: int = typer.Option(Latent.patience, "--patience", min=1, help="Stop when validation stalls this long."),
    seed: int = typer.Option(Latent.seed, "--seed", min=0, help="Seed of the autoencoders' initialisation and "
                                                                "shuffling."),
) -> None:
    """Autoencoder (tanh and linear) and PCA latent spaces; Table 3.1 and Fig. 3.7."""
    from dmptools.experiments.throwing import latent_experiment, latent_table

    with _errors_as_messages():
        result = latent_experiment(data, out, Latent(epochs=epochs, patience=patience, seed=seed), progress=typer.echo)
    _show(latent_table(result["table_3_1"]), out)


@app.command("gpr")
def gpr(
    latent: Path = typer.Option(..., "--latent", help="Folder written by `dmptools throw-rl latent`."),
    out: Path = typer.Option(..., "--out", parser=out_path,
                             help="Folder for gpr.md/json/csv/png."),
    seed: int = typer.Option(GPR.seed, "--seed", min=0, help="Seed of the GPR optimiser restarts."),
    restarts: int = typer.Option(GPR.restarts, "--restarts", min=1, help="Random restarts of each GP's optimiser."),
    models: list[str] = typer.Option(list(GPR.models), "--model",
                                     help="GP model, repeatable (the first is Table 3.2's): dissertation (one GP "
                                     "per parameter, additive kernel 3.13), shared (one GP, product RBF) or "
                                     "per-output (one GP per parameter, product RBF)."),
    release: str = typer.Option(GPR.release, "--release", help="The training grid's releases: continued (one "
                                "branch of solutions, smooth in the target) or best (each target's best minimum)."),
) -> None:
    """GPR from target to parameters in the DMP, AE and PCA spaces; Table 3.2 and Fig. 3.13."""
    from dmptools.experiments.throwing import GP_MODEL_NAMES, GPR_NAMES, gpr_table, gpr_table_experiment

    with _errors_as_messages():
        result = gpr_table_experiment(latent, out, GPR(seed=seed, models=tuple(models), restarts=restarts,
                                                                  release=release),
                                      progress=lambda k: typer.echo(f"done: {GPR_NAMES[k]}"))
    _show([line for m, t in result["by_model"].items() for line in (f"GP model: {GP_MODEL_NAMES[m]}", *gpr_table(t))],
          out)


@app.command("rl")
def rl(
    data: Path = typer.Option(..., "--data", help="Throwing dataset (the initial throw and the spaces' spread)."),
    latent: Path = typer.Option(..., "--latent", help="Folder written by `dmptools throw-rl latent`."),
    out: Path = typer.Option(..., "--out", parser=out_path,
                             help="Folder for rl.md/json/csv/png."),
    runs: int = typer.Option(RL.runs, "--runs", min=1, help="Sessions per target and space."),
    max_rollouts: int = typer.Option(RL.max_rollouts, "--max-rollouts", min=1, help="Rollouts per session at most."),
    seed: int = typer.Option(RL.seed, "--seed", min=0, help="Offset of every session's seed (a replicate)."),
    holder: str = typer.Option(RL.holder, "--holder", help="The simulated holder: contact (the ball rests in it "
                               "and can be lost before the throw), decelerate (held until the hand slows down) or "
                               "plate (contact forces alone, releases late)."),
    sigma_dmp: float = typer.Option(RL.sigma_dmp, "--sigma-dmp", help="Exploration noise in the DMP space, times "
                                    "the dataset's spread of each parameter."),
    sigma_pca: float = typer.Option(RL.sigma_pca, "--sigma-pca", help="Exploration noise in the PCA space, times "
                                    "the spread of each component."),
    sigma_ae: float = typer.Option(RL.sigma_ae, "--sigma-ae", help="Exploration noise in the AE space, times the "
                                   "spread of each latent value."),
    targets: list[str] = typer.Option([], "--target", parser=point, metavar="D,H",
                                      help="A target's distance and height, m, repeatable (default: Fig. 3.10's "
                                      + "; ".join(f"{d:g},{h:g}" for d, h in RL().targets) + ")."),
    jobs: int = typer.Option(2, "--jobs", min=1, help="Worker processes (one thread each)."),
) -> None:
    """Reward-weighted policy learning in the DMP, PCA and AE spaces; Figs. 3.9 and 3.10."""
    from dmptools.cli.progress import count_progress
    from dmptools.experiments.throwing import rl_experiment, rl_table

    with _errors_as_messages(), count_progress("RL sessions") as progress:
        config = RL(runs=runs, max_rollouts=max_rollouts, seed=seed, holder=holder, sigma_dmp=sigma_dmp,
                    sigma_pca=sigma_pca, sigma_ae=sigma_ae, **({"targets": tuple(targets)} if targets else {}))
        summary = rl_experiment(data, latent, out, config, jobs=jobs, progress=progress)
    _show(rl_table(summary), out)


@app.command("augment")
def augment(
    data: Path = typer.Option(..., "--data", help="Throwing dataset (its arm)."),
    latent: Path = typer.Option(..., "--latent", help="Folder written by `dmptools throw-rl latent`."),
    out: Path = typer.Option(..., "--out", parser=out_path,
                             help="Folder for aug.md/json/csv/png."),
    repetitions: int = typer.Option(Augment.repetitions, "--repetitions", min=1, help="Repetitions per space."),
    additions: int = typer.Option(Augment.additions, "--additions", min=1, help="Random targets added per repetition."),
    seed: int = typer.Option(Augment.seed, "--seed", min=0, help="Offset of every repetition's seed (a replicate)."),
    model: str = typer.Option(Augment.model, "--model", help="GP model: dissertation (one GP per parameter, "
                              "additive kernel 3.13) or shared (one GP, product RBF)."),
    jobs: int = typer.Option(2, "--jobs", min=1, help="Worker processes (one thread each)."),
) -> None:
    """Incremental dataset augmentation for GPR (Algorithm 3.1) in the three spaces; Fig. 3.14."""
    from dmptools.cli.progress import count_progress
    from dmptools.experiments.throwing import augment_table, augmentation_experiment

    with _errors_as_messages(), count_progress("augmentation runs") as progress:
        config = Augment(repetitions=repetitions, additions=additions, seed=seed, model=model)
        summary = augmentation_experiment(data, latent, out, config, jobs=jobs, progress=progress)
    _show(augment_table(summary), out)
