"""Latent spaces of throwing DMPs (3.1.2-3.1.3): the autoencoder reproduces throws better than PCA."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from dmptools.cli import app
from dmptools.throwing.dataset import generate_dataset
from dmptools.throwing.latent import Autoencoder, fit_pca, reproduction_errors


@pytest.fixture(scope="module")
def throws(tmp_path_factory):
    path = tmp_path_factory.mktemp("throws") / "t16.npz"
    generate_dataset(per_metre=16).save(path)
    return path


def test_autoencoder_shape_and_ablation():
    ae = Autoencoder()
    sizes = [m.out_features for m in ae.modules() if hasattr(m, "out_features")]
    assert sizes == [15, 10, 3, 10, 15, 67]
    lin = Autoencoder(activation="linear")
    assert sum(p.numel() for p in lin.parameters()) == sum(p.numel() for p in ae.parameters())
    with pytest.raises(ValueError, match="activation"):
        Autoencoder(activation="relu")


def test_reproduction_error_is_zero_for_the_original():
    data = generate_dataset(per_metre=2)
    e = reproduction_errors(data.spec, data.dmp_params, data.dmp_params)
    assert np.all(e == 0)
    pca = fit_pca(data.dmp_params[:30])
    assert pca.encode(data.dmp_params).shape == (len(data), 3)


def test_latent_experiment_table_3_1(throws, tmp_path):
    # 2,000 epochs: on this small grid (760 training throws) of smoothly varying releases PCA's error
    # is 0.023 rad, and the autoencoder passes it only after about 1,000 epochs (0.032 rad at 800).
    # Patience 200: with the default 50 its validation error stalls long enough to stop it at 0.029
    # rad where NumPy's AVX-512 functions generate the throws (they differ from the AVX2 ones in the
    # last bits); with 200 it reaches 0.019 there
    res = CliRunner().invoke(app, ["throw-rl", "latent", "--data", str(throws), "--out", str(tmp_path / "lat"),
                                   "--epochs", "2000", "--patience", "200"])
    assert res.exit_code == 0, res.output
    table = json.loads((tmp_path / "lat" / "latent.json").read_text())["table_3_1"]
    assert table["ae-tanh"]["mean_rad"] < table["pca"]["mean_rad"]  # the dissertation's ordering (Table 3.1)
    for name in ("latent.md", "latent.csv", "latent.png", "ae-tanh.pt", "ae-linear.pt", "pca.npz"):
        assert (tmp_path / "lat" / name).stat().st_size > 0
    rows = (tmp_path / "lat" / "latent.csv").read_text().splitlines()
    assert rows[0].startswith("test_index,distance,height") and len(rows) - 1 == table["pca"]["n_test"]
    shown = [line for line in res.output.splitlines() if line.startswith("|")]  # one renderer: latent.md's table
    assert len(shown) == 2 + 3 and all(line in (tmp_path / "lat" / "latent.md").read_text() for line in shown)


def test_gpr_generalises_to_targets_in_between():
    from dmptools.throwing.gpr import grids, gpr_experiment

    train, test = grids(10, 7)  # the dissertation's grids (3.4.3)
    assert train.shape == (100, 2) and test.shape == (49, 2)
    # every test target lies strictly inside the training box, between training targets
    assert test[:, 0].min() > train[:, 0].min() and test[:, 0].max() < train[:, 0].max()
    # the DMP space alone: the latent spaces are tested through the CLI
    both = gpr_experiment({}, n_train=10, n_test=7, models=("dissertation", "shared", "per-output"), restarts=2)
    for model in ("dissertation", "shared", "per-output"):
        res = both[model]["dmp"]
        assert res["errors"].shape == (49,) and np.median(res["errors"]) < 0.1, model  # metres
        assert res["train_fit"] < 0.5, model
    # one GP per parameter: as many fitted kernels as the DMP has parameters, each its own
    kernels = both["dissertation"]["dmp"]["kernel"].split("; ")
    assert len(kernels) > 10 and len(set(kernels)) > 1 and all("AdditiveRBF" in k for k in kernels)
    assert "AdditiveRBF" not in both["shared"]["dmp"]["kernel"]
    per_output = both["per-output"]["dmp"]["kernel"].split("; ")  # one product-RBF GP per parameter
    assert len(per_output) == len(kernels) and not any("AdditiveRBF" in k for k in per_output)


def test_additive_kernel_is_a_sum_of_one_dimensional_rbfs_and_its_gradient_is_right():
    """(3.13): sum_i exp(-(q_i - q'_i)^2 / (2 l_i^2)), against scikit-learn's RBF on each column;
    the gradient with respect to log(l_i) against central differences."""
    from sklearn.gaussian_process.kernels import RBF

    from dmptools.throwing.gpr import AdditiveRBF

    rng = np.random.default_rng(0)
    X, Y = rng.uniform(0, 3, (7, 2)), rng.uniform(0, 3, (5, 2))
    k = AdditiveRBF(length_scale=[0.4, 1.3])
    ref = RBF(0.4)(X[:, :1], Y[:, :1]) + RBF(1.3)(X[:, 1:], Y[:, 1:])
    np.testing.assert_allclose(k(X, Y), ref, rtol=1e-14)
    np.testing.assert_allclose(k.diag(X), np.diag(k(X)), rtol=1e-14)
    K, dK = k(X, eval_gradient=True)
    h = 1e-6
    for i in range(2):
        up, down = k.theta.copy(), k.theta.copy()
        up[i] += h
        down[i] -= h
        fd = (k.clone_with_theta(up)(X) - k.clone_with_theta(down)(X)) / (2 * h)
        np.testing.assert_allclose(dK[..., i], fd, atol=1e-8)


def test_dissertation_gpr_predicts_the_posterior_mean_of_each_parameter():
    """Each output's prediction is (3.12) with its own fitted hyperparameters, computed here by
    hand; an additive function of the query is learnt from 30 points."""
    from dmptools.throwing.gpr import fit_gpr

    rng = np.random.default_rng(1)
    Q = rng.uniform([1.5, 0.0], [3.0, 1.5], (30, 2))
    f = lambda q: np.column_stack([np.sin(2 * q[:, 0]) + q[:, 1] ** 2, 3 * q[:, 0] - np.cos(3 * q[:, 1])])
    theta = f(Q)
    gp = fit_gpr(Q, theta, seed=0, model="dissertation")
    Qs = rng.uniform([1.6, 0.1], [2.9, 1.4], (20, 2))
    pred = gp.predict(Qs)
    for j, g in enumerate(gp.gps):
        k = g.kernel_
        signal, noise = k.k1, k.k2.noise_level
        z = (theta[:, j] - gp.mean[j]) / gp.scale[j]
        mean = signal(Qs, Q) @ np.linalg.solve(signal(Q) + noise * np.eye(len(Q)), z)
        np.testing.assert_allclose(pred[:, j], mean * gp.scale[j] + gp.mean[j], rtol=1e-6, atol=1e-8)
    assert gp.gps[0].kernel_ != gp.gps[1].kernel_
    assert np.abs(pred - f(Qs)).max() < 0.05 * np.abs(theta).max()


def test_gp_models_are_checked_where_they_are_chosen():
    from dmptools.experiments.configs import GPR, Augment
    from dmptools.throwing.gpr import fit_gpr

    for bad in (("sparse",), (), ("shared", "shared")):
        with pytest.raises(ValueError, match="GP models must be distinct names from dissertation, shared"):
            GPR(models=bad)
    with pytest.raises(ValueError, match="GP models must be distinct"):
        Augment(model="sparse")
    with pytest.raises(ValueError, match="unknown GP model 'sparse'"):
        fit_gpr(np.zeros((3, 2)), np.zeros((3, 1)), model="sparse")
    assert GPR(models=["shared"]).models == ("shared",)  # as read back from a step's JSON


def test_gpr_command(throws, tmp_path):
    runner = CliRunner()
    assert runner.invoke(app, ["throw-rl", "latent", "--data", str(throws), "--out", str(tmp_path / "lat"),
                               "--epochs", "50"]).exit_code == 0
    res = runner.invoke(app, ["throw-rl", "gpr", "--latent", str(tmp_path / "lat"), "--out", str(tmp_path / "gpr"),
                              "--restarts", "2"])
    assert res.exit_code == 0, res.output
    doc = json.loads((tmp_path / "gpr" / "gpr.json").read_text())
    table = doc["table_3_2"]
    assert set(table) == {"dmp", "ae-tanh", "pca"} and all(v["n_test"] == 49 for v in table.values())
    assert doc["models"] == ["dissertation", "shared", "per-output"] and doc["by_model"]["dissertation"] == table
    assert doc["restarts"] == 2 and doc["release"] == "continued"
    assert set(doc["by_model"]["shared"]) == set(table) and doc["by_model"]["shared"] != table
    assert (tmp_path / "gpr" / "gpr.png").stat().st_size > 0
    rows = (tmp_path / "gpr" / "gpr.csv").read_text().splitlines()
    assert len(rows) == 50 and rows[0].split(",") == ["distance", "height", "error_dmp_m", "error_ae-tanh_m",
                                                       "error_pca_m", "error_dmp_shared_m", "error_ae-tanh_shared_m",
                                                       "error_pca_shared_m", "error_dmp_per-output_m",
                                                       "error_ae-tanh_per-output_m", "error_pca_per-output_m"]
    means = {k: np.mean([float(r.split(",")[2 + i]) for r in rows[1:]]) for i, k in enumerate(("dmp", "ae-tanh"))}
    assert means == pytest.approx({k: table[k]["mean_m"] for k in means}, rel=1e-5)
    shown = [line for line in res.output.splitlines() if line.startswith("|")]
    assert len(shown) == 3 * (2 + 3) and all(line in (tmp_path / "gpr" / "gpr.md").read_text() for line in shown)
    res = runner.invoke(app, ["throw-rl", "gpr", "--latent", str(tmp_path / "none"), "--out", str(tmp_path / "g2")])
    assert res.exit_code == 1 and "throw-rl latent" in res.output


def test_rl_in_a_latent_space_improves_its_reward(throws, tmp_path):
    from dmptools.throwing.dataset import load_dataset
    from dmptools.throwing.latent import fit_autoencoder
    from dmptools.throwing.rl import reward, rl_run
    from dmptools.throwing.sim import ThrowSimulator

    data = load_dataset(throws)
    P = data.dmp_params
    ae = fit_autoencoder(P[data.split == 0], P[data.split == 1], epochs=200, patience=30)
    sim = ThrowSimulator(data.arm)
    p0 = P[int(np.argmin(np.linalg.norm(data.targets - [2.5, 0.75], axis=1)))]
    z0 = ae.encode(p0[None])[0]
    run = rl_run(sim, data.spec, z0, 0.5 * ae.encode(P).std(0), [3.2, 1.0], decode=ae.decode, bounds=(-1, 1),
                 seed=3, max_rollouts=40, m_best=3)
    first = sim.throw_dmp(ae.decode(z0[None])[0], data.spec, target=[3.2, 1.0]).miss
    assert reward(run.misses.min()) > reward(first) and run.misses.min() < 0.5 * first
    assert len(run.misses) <= 40 and np.all(np.isfinite(run.misses)) and run.lost.shape == run.misses.shape


def test_a_lost_ball_is_never_a_hit(monkeypatch):
    """A rollout that loses the ball scores as the 10 m penalty, even where the dropped ball
    happens to pass the target; a throw that passes it is a hit."""
    from types import SimpleNamespace

    from dmptools.throwing import rl
    from dmptools.throwing.sim import ThrowResult

    def sim(lost):
        res = ThrowResult(True, 0.5, np.zeros(2), np.zeros(2), np.zeros((2, 2)), 0.001, 3.0, lost)
        return SimpleNamespace(throw_dmp=lambda params, spec, target: res)

    monkeypatch.setattr(rl, "executable", lambda sim, spec, params: True)
    dropped = rl.rl_run(sim(True), None, np.zeros(3), 0.1, [3.0, 1.0], max_rollouts=7)
    assert dropped.first_hit is None and len(dropped.misses) == 7
    assert np.all(dropped.misses == rl.PENALTY_M) and dropped.lost.all()
    thrown = rl.rl_run(sim(False), None, np.zeros(3), 0.1, [3.0, 1.0], max_rollouts=7)
    assert thrown.first_hit == 1 and thrown.misses.tolist() == [0.001] and not thrown.lost.any()


def test_rl_command(throws, tmp_path):
    from scipy.stats import binomtest

    runner = CliRunner()
    assert runner.invoke(app, ["throw-rl", "latent", "--data", str(throws), "--out", str(tmp_path / "lat"),
                               "--epochs", "50"]).exit_code == 0
    res = runner.invoke(app, ["throw-rl", "rl", "--data", str(throws), "--latent", str(tmp_path / "lat"), "--out",
                              str(tmp_path / "rl"), "--runs", "1", "--max-rollouts", "6", "--jobs", "2",
                              "--target", "2,0.5", "--target", "3.2,1"])
    assert res.exit_code == 0, res.output
    written = json.loads((tmp_path / "rl" / "rl.json").read_text())
    summary = written["summary"]
    assert written["targets"] == [[2.0, 0.5], [3.2, 1.0]]
    assert set(summary) == {"dmp", "pca", "ae-tanh"} and all(v["sessions"] == 2 for v in summary.values())
    rows = (tmp_path / "rl" / "rl.csv").read_text().splitlines()
    assert rows[0] == "space,target_distance,target_height,run,rollout,miss_m,lost" and len(rows) > 9
    lost = {}
    for r in rows[1:]:
        lost.setdefault(r.split(",")[0], []).append(int(r.split(",")[-1]))
    for space, v in summary.items():  # the summary's share of lost balls is the CSV's
        assert v["lost_share"] == pytest.approx(np.mean(lost[space]))
        ci = binomtest(v["hits"], v["sessions"]).proportion_ci(method="exact")
        assert v["hit_share_ci95"] == pytest.approx([ci.low, ci.high]) and v["hits"] == round(v["hit_share"] * 2)
    meta = written
    assert meta["holder"] == "contact" and set(meta["sigma"]) == set(summary)
    assert (tmp_path / "rl" / "rl.png").stat().st_size > 0
    bad = runner.invoke(app, ["throw-rl", "rl", "--data", str(throws), "--latent", str(tmp_path / "lat"), "--out",
                              str(tmp_path / "rl2"), "--sigma-ae", "0", "--runs", "1"])
    assert bad.exit_code == 1 and "RL.sigma_ae must be a number in (0, 10]" in bad.output
    assert not (tmp_path / "rl2").exists()
    bad = runner.invoke(app, ["throw-rl", "rl", "--data", str(throws), "--latent", str(tmp_path / "lat"), "--out",
                              str(tmp_path / "rl2"), "--target", "3;1"])
    assert bad.exit_code != 0 and "DISTANCE,HEIGHT" in bad.output and not (tmp_path / "rl2").exists()


def test_rl_summary_counts_hits_lost_balls_and_the_interval():
    from scipy.stats import binomtest

    from dmptools.experiments.throwing import rl_summary

    s = rl_summary([(3, [True, False, False]), (None, [False] * 5), (None, [True] * 5)], max_rollouts=5)
    assert s["first_hits"] == [3, 5, 5] and s["rollouts_to_first_hit_mean"] == pytest.approx(13 / 3)
    assert s["hits"] == 1 and s["sessions"] == 3 and s["lost_share"] == pytest.approx(6 / 13)
    ci = binomtest(1, 3).proportion_ci(method="exact")
    assert s["hit_share_ci95"] == pytest.approx([ci.low, ci.high]) and 0 < ci.low < 1 / 3 < ci.high < 1


def test_augmentation_lowers_the_throwing_error(throws, tmp_path):
    from dmptools.throwing import Arm
    from dmptools.throwing.gpr import augmentation_run

    misses = augmentation_run(None, Arm(), seed=1, additions=25)  # the DMP space
    assert misses.shape == (25,) and misses[-10:].mean() < misses[:5].mean()
    runner = CliRunner()
    assert runner.invoke(app, ["throw-rl", "latent", "--data", str(throws), "--out", str(tmp_path / "lat"),
                               "--epochs", "50"]).exit_code == 0
    res = runner.invoke(app, ["throw-rl", "augment", "--data", str(throws), "--latent", str(tmp_path / "lat"),
                              "--out", str(tmp_path / "aug"), "--repetitions", "1", "--additions", "4"])
    assert res.exit_code == 0, res.output
    summary = json.loads((tmp_path / "aug" / "aug.json").read_text())["summary"]
    assert set(summary) == {"dmp", "pca", "ae-tanh"}
    rows = [r.split(",") for r in (tmp_path / "aug" / "aug.csv").read_text().splitlines()[1:]]
    assert len(rows) == 3 * 4
    for space, s in summary.items():  # 4 additions: the "first" mean is over those 4, named as such
        assert s["first_n"] == 4 and "first_10_mean_m" not in s
        assert s["first_mean_m"] == pytest.approx(np.mean([float(r[3]) for r in rows if r[0] == space]), rel=1e-5)
    assert "first 4 added" in (tmp_path / "aug" / "aug.md").read_text()


def test_latent_files_round_trip_and_an_unversioned_folder_still_loads(tmp_path):
    """The written spaces load back to the same maps; a folder written before the format had a
    version (no format keys) is read with the same checks."""
    import io

    import torch

    from dmptools.throwing.latent import fit_autoencoder, latent_space_files, load_latent_spaces

    data = generate_dataset(per_metre=4)
    P = data.dmp_params
    spaces = {"pca": fit_pca(P[:40]),
              **{f"ae-{a}": fit_autoencoder(P[:40], P[40:], a, epochs=2, patience=2) for a in ("tanh", "linear")}}
    for name, content in latent_space_files(spaces).items():
        (tmp_path / name).write_bytes(content)
    loaded = load_latent_spaces(tmp_path)
    for k, s in spaces.items():
        np.testing.assert_allclose(loaded[k].decode(loaded[k].encode(P)), s.decode(s.encode(P)), rtol=1e-6)
    old = tmp_path / "old"
    old.mkdir()
    for k in ("ae-tanh", "ae-linear"):
        s, b = spaces[k], io.BytesIO()
        torch.save({"state_dict": s.model.state_dict(), "mean": torch.as_tensor(s.standardiser.mean),
                    "scale": torch.as_tensor(s.standardiser.scale)}, b)
        (old / f"{k}.pt").write_bytes(b.getvalue())
    pca = spaces["pca"]
    np.savez(old / "pca.npz", components=pca.model.components_, pca_mean=pca.model.mean_, mean=pca.standardiser.mean,
             scale=pca.standardiser.scale, explained_variance=pca.model.explained_variance_)
    legacy = load_latent_spaces(old)
    np.testing.assert_allclose(legacy["pca"].encode(P), pca.encode(P))
    with np.load(old / "pca.npz") as z:
        arrays = {k: z[k] for k in z.files}
    np.savez(old / "pca.npz", **{**arrays, "scale": -arrays["scale"]})
    with pytest.raises(ValueError, match="pca.npz: scale must be positive"):
        load_latent_spaces(old)


def test_a_worker_setup_error_reaches_the_caller_as_itself(tmp_path):
    """What a worker could not load is raised by its first job as the error itself (file and
    problem), not as BrokenProcessPool; stop_workers kills a pool's workers at once."""
    import time
    from concurrent.futures import ProcessPoolExecutor

    from dmptools.experiments import throwing as T
    from dmptools.parallel import stop_workers

    T._worker_setup(str(tmp_path / "none.npz"), str(tmp_path), (2.5, 0.75))
    try:
        with pytest.raises((ValueError, OSError), match="none.npz"):
            T._rl_job(("dmp", 0, 0, 2, 0))
    finally:
        T._WORKER.clear()
    pool = ProcessPoolExecutor(2)
    futures = [pool.submit(time.sleep, 600) for _ in range(3)]
    while not any(f.running() for f in futures):
        time.sleep(0.05)
    pids = [p.pid for p in pool._processes.values()]
    stop_workers(pool)

    def alive(pid: int) -> bool:  # from /proc: Process.is_alive() races with the pool's own reaping
        try:
            return open(f"/proc/{pid}/stat").read().split()[2] != "Z"
        except OSError:
            return False

    assert pids and not any(alive(pid) for pid in pids)
