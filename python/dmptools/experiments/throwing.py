"""The throwing experiments of chapter 3 as functions that write their results (.md, .json,
.csv, .png) into a folder, and the one renderer of each result (``*_table``), which the .md file,
the reproduce report and ``dmptools throw-rl`` all print. The methods are in dmptools.throwing.

``latent_experiment``: the autoencoder, its linear ablation and PCA on the training split of a
throwing dataset; the reproduction errors (3.32) on its test split (Table 3.1) and the latent
space of the autoencoder coloured by target distance (Fig. 3.7). ``gpr_table_experiment``: Table
3.2 and Fig. 3.13. ``rl_experiment``: Figs. 3.9 and 3.10. ``augmentation_experiment``: Fig. 3.14.
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from dmptools.experiments.configs import GPR, RL, Augment, Latent
from dmptools.experiments.published import TABLE_3_1, TABLE_3_2
from dmptools.fileio import output_dir, save_figure, write_atomic
from dmptools.parallel import check_parallel, stop_workers
from dmptools.throwing.dataset import load_dataset
from dmptools.throwing.latent import FILES as LATENT_FILES
from dmptools.throwing.latent import fit_autoencoder, fit_pca, latent_space_files, reproduction_errors

NAMES = {"ae-tanh": "AE", "pca": "PCA", "ae-linear": "AE with linear activation functions"}


def latent_experiment(data_path: str | os.PathLike, out: str | os.PathLike, config: Latent = Latent(),
                      progress: Callable[[str], None] | None = None) -> dict:
    """Writes latent.md, latent.json, latent.csv (per test DMP), latent.png and the fitted spaces
    (ae-tanh.pt, ae-linear.pt: tensors only; pca.npz) into ``out``. Returns the table."""
    with output_dir(out, files=("latent.md", "latent.json", "latent.csv", "latent.png", *LATENT_FILES)) as out:
        epochs, patience, seed = config.epochs, config.patience, config.seed
        data = load_dataset(data_path)
        P = data.dmp_params
        train, val, test = (P[data.split == k] for k in (0, 1, 2))
        if min(len(train), len(val), len(test)) < 5:
            raise ValueError(f"the dataset's splits are too small ({len(train)}, {len(val)}, {len(test)} throws)")
        spaces = {"pca": fit_pca(train)}
        for act in ("tanh", "linear"):
            if progress:
                progress(f"training the {act} autoencoder")
            spaces[f"ae-{act}"] = fit_autoencoder(train, val, act, epochs=epochs, patience=patience, seed=seed)
        errors = {k: reproduction_errors(data.spec, test, s.decode(s.encode(test))) for k, s in spaces.items()}
        table = {k: {"mean_rad": float(e.mean()), "std_rad": float(e.std(ddof=1)), "n_test": int(len(e)),
                     "published": TABLE_3_1[k]} for k, e in errors.items()}
        result = {"dataset": str(Path(data_path).resolve()), "n_train": len(train), "n_val": len(val),
                  "epochs": epochs, "patience": patience, "seed": seed, "table_3_1": table}
        write_atomic(out / "latent.json", (json.dumps(result, indent=2) + "\n").encode())
        lines = ["# Reproduction errors of the latent spaces (Table 3.1)", "",
                 f"Test split: {len(test)} throws; eq. (3.32), mean ± std over the test DMPs, joint space.", "",
                 *latent_table(table)]
        write_atomic(out / "latent.md", ("\n".join(lines) + "\n\n![latent space](latent.png)\n").encode())
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["test_index", "distance", "height", *(f"error_{k}_rad" for k in errors)])
        targets = data.targets[data.split == 2]
        for i in range(len(test)):
            w.writerow([i, f"{targets[i, 0]:.4f}", f"{targets[i, 1]:.4f}", *(f"{errors[k][i]:.6g}" for k in errors)])
        write_atomic(out / "latent.csv", buf.getvalue().encode())
        for name, content in latent_space_files(spaces).items():
            write_atomic(out / name, content)
        _latent_figure(spaces["ae-tanh"].encode(P), data.targets[:, 0], out / "latent.png")
        return result


def _latent_figure(z: np.ndarray, distance: np.ndarray, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 5), dpi=100)
    ax = fig.add_subplot(projection="3d")
    sc = ax.scatter(z[:, 0], z[:, 1], z[:, 2], c=distance, s=2, cmap="viridis")
    fig.colorbar(sc, ax=ax, label="target distance, m", shrink=0.7)
    ax.set(xlabel="z1", ylabel="z2", zlabel="z3", title="autoencoder latent space (Fig. 3.7)")
    save_figure(fig, path)


def latent_table(table: dict) -> list[str]:
    """Table 3.1 in Markdown: each space's error beside the dissertation's."""
    return ["| latent space (3 dimensions) | joint trajectory error, rad | dissertation |", "|---|---|---|",
            *(f"| {NAMES[k]} | {v['mean_rad']:.4f} ± {v['std_rad']:.4f} | {v['published'][0]:.4f} ± "
              f"{v['published'][1]:.4f} |" for k, v in table.items())]


GPR_NAMES = {"dmp": "GPR in DMP parameter space", "ae-tanh": "GPR in AE-based latent space",
             "pca": "GPR in PCA-based latent space"}


def gpr_table_experiment(latent_dir: str | os.PathLike, out: str | os.PathLike, config: GPR = GPR(),
                         progress: Callable[[str], None] | None = None) -> dict:
    """Table 3.2 and Fig. 3.13: GPR trained on the 10 x 10 grid, tested on the 7 x 7 grid in between
    (``n_train``, ``n_test`` per side), in the DMP space and in the AE and PCA spaces of
    ``latent_dir``, for each GP model of ``config.models``. Returns {"table_3_2": the first model's
    table, "by_model": every model's}; gpr.json holds both, gpr.csv the first model's errors as
    ``error_<space>_m`` and the others' as ``error_<space>_<model>_m``; gpr.md and gpr.png too."""
    seed, n_train, n_test, models = config.seed, config.n_train, config.n_test, config.models
    from dmptools.throwing.gpr import gpr_experiment
    from dmptools.throwing.latent import load_latent_spaces

    with output_dir(out, files=("gpr.json", "gpr.md", "gpr.csv", "gpr.png")) as out:
        spaces = load_latent_spaces(latent_dir)
        res = gpr_experiment({"ae-tanh": spaces["ae-tanh"], "pca": spaces["pca"]}, seed=seed, progress=progress,
                             n_train=n_train, n_test=n_test, models=models, restarts=config.restarts,
                             release=config.release)
        tables = {m: {k: {"mean_m": float(v["errors"].mean()), "std_m": float(v["errors"].std(ddof=1)),
                          "n_test": int(len(v["errors"])), "n_train": v["n_train"], "kernel": v["kernel"],
                          "published": TABLE_3_2[k]} for k, v in r.items()} for m, r in res.items()}
        table = tables[models[0]]
        write_atomic(out / "gpr.json", json.dumps({"latent": str(Path(latent_dir).resolve()), "seed": seed,
                                                   "restarts": config.restarts, "models": list(models),
                                                   "release": config.release,
                                                   "table_3_2": table,
                                                   "by_model": tables}, indent=2) + "\n")
        lines = ["# GPR throwing errors (Table 3.2)", "",
                 "Distance between the target and the closest point of the simulated ball flight, m; "
                 f"{n_test} x {n_test} test targets.", ""]
        for m in models:
            lines += [f"GP model: {GP_MODEL_NAMES[m]}.", "", *gpr_table(tables[m]), ""]
        write_atomic(out / "gpr.md", "\n".join(lines) + "\n![errors](gpr.png)\n")
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        first = res[models[0]]
        test = next(iter(first.values()))["test"]
        columns = [(m, k, f"error_{k}_m" if m == models[0] else f"error_{k}_{m}_m") for m in models for k in first]
        w.writerow(["distance", "height", *(c for _, _, c in columns)])
        for i in range(len(test)):
            w.writerow([f"{test[i, 0]:.4f}", f"{test[i, 1]:.4f}",
                        *(f"{res[m][k]['errors'][i]:.6g}" for m, k, _ in columns)])
        write_atomic(out / "gpr.csv", buf.getvalue())
        _gpr_figure(first, out / "gpr.png")
        return {"table_3_2": table, "by_model": tables}


GP_MODEL_NAMES = {"dissertation": "one GP per parameter, additive kernel (3.13), as in the dissertation",
                  "shared": "one GP for all parameters, product RBF kernel",
                  "per-output": "one GP per parameter, product RBF kernel"}


def gpr_table(table: dict) -> list[str]:
    """Table 3.2 in Markdown: each space's throwing error beside the dissertation's."""
    return ["| space | throwing error, m | dissertation |", "|---|---|---|",
            *(f"| {GPR_NAMES[k]} | {v['mean_m']:.3f} ± {v['std_m']:.3f} | {v['published'][0]:.3f} ± "
              f"{v['published'][1]:.3f} |" for k, v in table.items())]


def _gpr_figure(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 3.8), dpi=100)
    axes = fig.subplots(1, len(res))
    vmax = max(float(v["errors"].max()) for v in res.values())
    for ax, (k, v) in zip(axes, res.items()):
        n = int(round(np.sqrt(len(v["errors"]))))
        d, h = v["test"][:, 0].reshape(n, n), v["test"][:, 1].reshape(n, n)
        cs = ax.contourf(d, h, v["errors"].reshape(n, n), levels=np.linspace(0, vmax, 11), cmap="viridis")
        ax.set(title=GPR_NAMES[k], xlabel="distance, m", ylabel="height, m")
    fig.colorbar(cs, ax=list(axes), label="throwing error, m")
    save_figure(fig, path)


RL_NAMES = {"dmp": "DMP", "pca": "PCA", "ae-tanh": "AE"}
_WORKER: dict = {}


def _rl_inputs(data_path: str, latent_dir: str, start: tuple[float, float]):
    """The dataset, the spaces (both validated) and the common initial throw."""
    from dmptools.throwing.latent import load_latent_spaces

    data = load_dataset(data_path)
    spaces = load_latent_spaces(latent_dir)
    j0 = int(np.argmin(np.linalg.norm(data.targets - np.asarray(start), axis=1)))
    return data, spaces, data.dmp_params[j0]


def _rl_setup(data_path: str, latent_dir: str, start: tuple[float, float], holder: str = "decelerate") -> None:
    """Per worker process: the dataset, the spaces, a simulator with ``holder``, and the common
    initial throw."""
    from dmptools.throwing.sim import ThrowSimulator

    torch.set_num_threads(1)
    data, spaces, p0 = _rl_inputs(data_path, latent_dir, start)
    _WORKER.update(data=data, spaces=spaces, sim=ThrowSimulator(data.arm, holder=holder), p0=p0)


def _worker_setup(*setup_args) -> None:
    """_rl_setup in a worker; an error is kept and raised by the worker's first job, so that it
    reaches the user as itself (naming the file and the problem), not as a BrokenProcessPool."""
    try:
        _rl_setup(*setup_args)
    except Exception as e:
        _WORKER["error"] = e


def _setup_error() -> None:
    if "error" in _WORKER:
        raise _WORKER["error"]


def _run_jobs(fn, work: list, setup_args: tuple, jobs: int, progress) -> list:
    """fn over ``work`` in ``jobs`` worker processes set up by _rl_setup (in order), or in this
    process when jobs is 1; ``progress(done, total)`` after each. The files are read and checked
    here first, before any worker starts; on an error or a signal the workers are stopped at once."""
    from concurrent.futures import ProcessPoolExecutor

    if jobs <= 1:
        _rl_setup(*setup_args)
        outputs, pool = map(fn, work), None
    else:
        _rl_inputs(*setup_args[:3])  # the dataset and the spaces validated here, before any worker starts
        pool = ProcessPoolExecutor(jobs, initializer=_worker_setup, initargs=setup_args)
        outputs = pool.map(fn, work)
    results = []
    try:
        for k, res in enumerate(outputs):
            results.append(res)
            if progress:
                progress(k + 1, len(work))
    except BaseException:
        if pool is not None:
            stop_workers(pool)
        raise
    if pool is not None:
        pool.shutdown()
    return results


def _rl_job(job: tuple[str, float, tuple[float, float], int, int]) -> tuple[list[float], int | None, list[bool]]:
    """One RL session (space, sigma, target, seed, max_rollouts): its misses, first hit and lost balls."""
    from dmptools.throwing.rl import rl_run

    _setup_error()
    space, sigma, target, seed, max_rollouts = job
    w = _WORKER
    data, p0 = w["data"], w["p0"]
    if space == "dmp":
        theta0, spread, decode, bounds = p0, data.dmp_params.std(0), (lambda x: x), None
    else:
        s = w["spaces"][space]
        theta0, spread, decode = s.encode(p0[None])[0], s.encode(data.dmp_params).std(0), s.decode
        bounds = (-1.0, 1.0) if space.startswith("ae") else None
    r = rl_run(w["sim"], data.spec, theta0, sigma * spread, target, decode=decode, bounds=bounds, seed=seed,
               max_rollouts=max_rollouts, m_best=3)
    return r.misses.tolist(), r.first_hit, r.lost.tolist()


def rl_sessions(data_path: str | os.PathLike, latent_dir: str | os.PathLike,
                sessions: list[tuple[str, float, tuple[float, float], int]], max_rollouts: int, holder: str,
                jobs: int = 2, start=(2.5, 0.75), progress: Callable[[int, int], None] | None = None) -> list[tuple]:
    """RL sessions (space, sigma times the space's spread, target, seed), all from the dataset's
    throw nearest to ``start``, in ``jobs`` worker processes: per session, in order, its misses,
    its first hit (None: none) and which rollouts lost the ball."""
    check_parallel("jobs", jobs)
    work = [(space, float(sigma), tuple(map(float, target)), int(seed), max_rollouts)
            for space, sigma, target, seed in sessions]
    return _run_jobs(_rl_job, work, (str(data_path), str(latent_dir), tuple(start), holder), jobs, progress)


def rl_experiment(data_path: str | os.PathLike, latent_dir: str | os.PathLike, out: str | os.PathLike,
                  config: RL = RL(), jobs: int = 2, start=(2.5, 0.75),
                  progress: Callable[[int, int], None] | None = None) -> dict:
    """Figs. 3.9 / 3.10: RL in the three spaces, ``config.runs`` sessions per target from one
    initial throw, in ``jobs`` worker processes (one thread each); rl.csv, rl.json, rl.md, rl.png.
    The summary has, per space, every session's rollouts to the first hit (the maximum where it
    never hit), in the same order of (target, session) for every space: sessions of one (target,
    session) share their random seed. It also has the share of rollouts that lost the ball."""
    check_parallel("jobs", jobs)
    with output_dir(out, files=("rl.csv", "rl.json", "rl.md", "rl.png")) as out:
        runs, max_rollouts = config.runs, config.max_rollouts
        targets = config.targets
        plan = [(space, ti, r) for space in RL_NAMES for ti in range(len(targets)) for r in range(runs)]
        done = rl_sessions(data_path, latent_dir, [(space, config.sigmas[space], targets[ti],
                                                    100_000 * config.seed + 1000 * ti + r) for space, ti, r in plan],
                           max_rollouts, config.holder, jobs, start, progress)
        results = [(space, ti, r, *res) for (space, ti, r), res in zip(plan, done)]
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["space", "target_distance", "target_height", "run", "rollout", "miss_m", "lost"])
        for space, ti, run, misses, _, lost in results:
            for i, (m, gone) in enumerate(zip(misses, lost)):
                w.writerow([space, *targets[ti], run, i + 1, f"{m:.6g}", int(gone)])
        write_atomic(out / "rl.csv", buf.getvalue().encode())
        summary = {space: rl_summary([(h, lost) for s, _, _, _, h, lost in results if s == space], max_rollouts)
                   for space in RL_NAMES}
        write_atomic(out / "rl.json", (json.dumps({"targets": targets, "runs": runs, "max_rollouts": max_rollouts,
                                                   "seed": config.seed, "holder": config.holder,
                                                   "sigma": config.sigmas, "summary": summary},
                                                  indent=2) + "\n").encode())
        lines = ["# Reinforcement learning in the three spaces (Figs. 3.9, 3.10)", "",
                 f"{len(targets)} targets x {runs} sessions per space, at most {max_rollouts} rollouts; a hit is a "
                 f"miss under 2 cm (sessions without a hit count as the maximum); holder {config.holder!r}.", "",
                 *rl_table(summary)]
        write_atomic(out / "rl.md", ("\n".join(lines) + "\n\n![convergence](rl.png)\n").encode())
        _rl_figure(results, max_rollouts, summary, out / "rl.png")
        return summary


def rl_summary(sessions: list[tuple[int | None, list[bool]]], max_rollouts: int) -> dict:
    """One space's sessions (first hit or None, lost ball per rollout): rollouts to the first hit
    (a session without a hit counts as ``max_rollouts``), their sd, the share of sessions that hit
    with its 95 % Clopper-Pearson interval, and the share of rollouts that lost the ball."""
    from scipy.stats import binomtest

    if not sessions:
        raise ValueError("rl_summary needs at least one session")
    hits = [h if h is not None else max_rollouts for h, _ in sessions]
    n_hit = sum(h is not None for h, _ in sessions)
    ci = binomtest(n_hit, len(hits)).proportion_ci(0.95, method="exact")
    rollouts = sum(len(lost) for _, lost in sessions)
    return {"rollouts_to_first_hit_mean": float(np.mean(hits)),
            "std": float(np.std(hits, ddof=1)) if len(hits) > 1 else 0.0,
            "hit_share": n_hit / len(hits), "hits": n_hit, "sessions": len(hits),
            "hit_share_ci95": [float(ci.low), float(ci.high)],
            "lost_share": sum(map(sum, (lost for _, lost in sessions))) / max(rollouts, 1),
            "first_hits": hits}


def rl_table(summary: dict) -> list[str]:
    """Fig. 3.10 in Markdown: rollouts to the first hit, the share of sessions that hit (with its
    95 % interval where the summary has one) and of rollouts that lost the ball, per space."""
    def hit(v: dict) -> str:
        ci = v.get("hit_share_ci95")
        return f"{100 * v['hit_share']:.0f} %" + (f" ({100 * ci[0]:.0f}-{100 * ci[1]:.0f} %)" if ci else "")

    return ["| space | rollouts to the first hit | sessions that hit (95 % interval) | rollouts that lost the ball |",
            "|---|---|---|---|",
            *(f"| {RL_NAMES[k]} | {v['rollouts_to_first_hit_mean']:.1f} ± {v['std']:.1f} | {hit(v)} | "
              f"{100 * v.get('lost_share', 0.0):.1f} % |" for k, v in summary.items())]


def _rl_figure(results, max_rollouts: int, summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4), dpi=100)
    ax, bx = fig.subplots(1, 2)
    colours = {"dmp": "tab:green", "pca": "tab:red", "ae-tanh": "tab:blue"}
    for space, colour in colours.items():
        curves = []
        for s, _, _, misses, *_ in results:
            if s == space:
                m = np.minimum(np.asarray(misses), PENALTY_PLOT)
                curves.append(np.concatenate([m, np.full(max_rollouts - len(m), m[-1])]))
        c = np.asarray(curves)
        mean = c.mean(0)
        half = 1.96 * c.std(0, ddof=1) / np.sqrt(len(c)) if len(c) > 1 else np.zeros_like(mean)
        x = np.arange(1, max_rollouts + 1)
        ax.plot(x, mean, color=colour, label=RL_NAMES[space])
        ax.fill_between(x, np.maximum(mean - half, 1e-3), mean + half, color=colour, alpha=0.2)
    ax.set(xlabel="rollout", ylabel="miss, m (after a hit: the hit)", yscale="log", title="convergence (Fig. 3.9)")
    ax.legend()
    names = list(summary)
    bx.bar([RL_NAMES[k] for k in names], [summary[k]["rollouts_to_first_hit_mean"] for k in names],
           yerr=[summary[k]["std"] for k in names], color=[colours[k] for k in names], capsize=4)
    bx.set(ylabel="rollouts to the first hit", title="first hit (Fig. 3.10)")
    fig.tight_layout()
    save_figure(fig, path)


PENALTY_PLOT = 2.0  # non-executable throws (10 m) are drawn at 2 m


def _aug_job(job: tuple[str, int, int, int, str]) -> tuple[str, int, list[float]]:
    from dmptools.throwing.gpr import augmentation_run

    _setup_error()
    space, rep, additions, seed, model = job
    w = _WORKER
    sp = None if space == "dmp" else w["spaces"][space]
    misses = augmentation_run(sp, w["data"].arm, seed=1000 * seed + rep, additions=additions, model=model)
    return space, rep, misses.tolist()


def augmentation_experiment(data_path: str | os.PathLike, latent_dir: str | os.PathLike, out: str | os.PathLike,
                            config: Augment = Augment(), jobs: int = 2,
                            progress: Callable[[int, int], None] | None = None) -> dict:
    """Algorithm 3.1 / Fig. 3.14 in the three spaces; aug.csv, aug.json, aug.md, aug.png in ``out``.
    Repetition r draws the same targets in every space (paired)."""
    check_parallel("jobs", jobs)
    with output_dir(out, files=("aug.csv", "aug.json", "aug.md", "aug.png")) as out:
        repetitions, additions = config.repetitions, config.additions
        work = [(s, r, additions, config.seed, config.model) for s in RL_NAMES for r in range(repetitions)]
        results = _run_jobs(_aug_job, work, (str(data_path), str(latent_dir), (2.5, 0.75)), jobs, progress)
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["space", "repetition", "added", "miss_m"])
        for space, rep, misses in results:
            for i, m in enumerate(misses):
                w.writerow([space, rep, i + 1, f"{m:.6g}"])
        write_atomic(out / "aug.csv", buf.getvalue().encode())
        curves = {s: np.array([m for sp, _, m in results if sp == s]) for s in RL_NAMES}
        tail, first = max(1, additions // 5), min(10, additions)
        summary = {s: {"first_mean_m": float(c[:, :first].mean()), "first_n": first,
                       "last_mean_m": float(c[:, -tail:].mean()), "last_n": tail, "repetitions": len(c),
                       "last_by_repetition": c[:, -tail:].mean(1).tolist()} for s, c in curves.items()}
        doc = {"repetitions": repetitions, "additions": additions, "seed": config.seed, "model": config.model,
               "summary": summary}
        write_atomic(out / "aug.json", json.dumps(doc, indent=2) + "\n")
        lines = ["# Incremental dataset augmentation (Algorithm 3.1, Fig. 3.14)", "",
                 f"{repetitions} repetitions per space, 4 initial throws, {additions} random targets each; GP model: "
                 f"{GP_MODEL_NAMES[config.model]}.", "",
                 *augment_table(summary)]
        write_atomic(out / "aug.md", ("\n".join(lines) + "\n\n![augmentation](aug.png)\n").encode())
        _aug_figure(curves, out / "aug.png")
        return summary


def first_mean(space: dict) -> float:
    """A space's mean miss over its first ``first_n`` added throws (min(10, additions)); aug.json
    files written before the key was named for what it holds call it ``first_10_mean_m``."""
    return space["first_mean_m"] if "first_mean_m" in space else space["first_10_mean_m"]


def augment_table(summary: dict) -> list[str]:
    """Fig. 3.14 in Markdown: the mean miss over the first 10 added throws and over the last ones."""
    some = next(iter(summary.values()))
    first, tail = some.get("first_n", 10), some["last_n"]
    return [f"| space | mean miss, first {first} added, m | mean miss, last {tail}, m |", "|---|---|---|",
            *(f"| {RL_NAMES[k]} | {first_mean(v):.3f} | {v['last_mean_m']:.3f} |" for k, v in summary.items())]


def _aug_figure(curves: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4), dpi=100)
    ax = fig.subplots()
    colours = {"dmp": "tab:green", "pca": "tab:red", "ae-tanh": "tab:blue"}
    for space, c in curves.items():
        x = np.arange(1, c.shape[1] + 1)
        mean = c.mean(0)
        half = 1.96 * c.std(0, ddof=1) / np.sqrt(len(c)) if len(c) > 1 else np.zeros_like(mean)
        ax.plot(x, mean, color=colours[space], label=RL_NAMES[space])
        ax.fill_between(x, np.maximum(mean - half, 1e-4), mean + half, color=colours[space], alpha=0.2)
    ax.set(xlabel="throws added to the GPR training set", ylabel="miss, m", yscale="log",
           title="incremental dataset augmentation (Fig. 3.14)")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path)
