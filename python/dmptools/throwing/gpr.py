"""Statistical generalisation by Gaussian process regression (3.2.2, 3.3.2, 3.4.3, 3.5.3.1).

Training set: throws at a 10 x 10 grid of targets (distance 1.5-3 m, height 0-1.5 m), each encoded
as a DMP and, for the latent spaces, projected onto them; every training throw is executed in
simulation in its representation and its query point is where its ball actually passed closest to
the intended target (3.4.3: "slightly different for each representation"). GPR (scikit-learn, a
constant times an anisotropic RBF plus white noise, one model for all outputs, outputs
standardised) maps query points to the representation's parameters. Test: the 7 x 7 targets in
between the training targets, away from the edge, each predicted, decoded and executed.
"""

from __future__ import annotations

import numpy as np

from dmptools.throwing.arm import Arm
from dmptools.throwing.dataset import throw_spec
from dmptools.throwing.sim import ThrowSimulator
from dmptools.throwing.throws import generate_throws

TRAIN_BOX = ((1.5, 3.0), (0.0, 1.5))


def grids(n_train: int, n_test: int) -> tuple[np.ndarray, np.ndarray]:
    """The n_train^2 training targets and the n_test^2 test targets in between them (3.4.3, Fig. 3.8:
    10 and 7; the experiments' defaults are dmptools.experiments.configs.GPR)."""
    (d0, d1), (h0, h1) = TRAIN_BOX
    d, h = np.linspace(d0, d1, n_train), np.linspace(h0, h1, n_train)
    train = np.column_stack([g.ravel() for g in np.meshgrid(d, h)])
    mid = lambda a: (a[:-1] + a[1:]) / 2
    skip = (n_train - 1 - n_test) // 2
    dm, hm = mid(d)[skip : skip + n_test], mid(h)[skip : skip + n_test]
    test = np.column_stack([g.ravel() for g in np.meshgrid(dm, hm)])
    return train, test


def _closest_point(path: np.ndarray, target: np.ndarray) -> np.ndarray:
    i = int(np.argmin(np.linalg.norm(path - target, axis=1)))
    return path[i]


class GPRMap:
    """Query points (n, 2) -> parameters (n, k): one scikit-learn GP over standardised outputs."""

    def __init__(self, gp, mean: np.ndarray, scale: np.ndarray):
        self.gp, self.mean, self.scale = gp, mean, scale

    def predict(self, queries) -> np.ndarray:
        return self.gp.predict(np.asarray(queries, dtype=np.float64)) * self.scale + self.mean


def fit_gpr(queries: np.ndarray, theta: np.ndarray, seed: int = 0, restarts: int = 2) -> GPRMap:
    """GPR (3.12) from queries (n, 2) to parameters (n, k): a constant times an anisotropic RBF plus
    white noise, hyperparameters by maximum likelihood, outputs standardised."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    import warnings

    from sklearn.exceptions import ConvergenceWarning

    theta = np.asarray(theta, dtype=np.float64)
    mean, scale = theta.mean(0), theta.std(0) + 1e-9 * (np.abs(theta).max() + 1.0)
    # bounds in metres and standardised units: with a handful of throws the likelihood is flat
    kernel = (ConstantKernel(1.0, (1e-2, 1e2)) * RBF(length_scale=[0.5, 0.5], length_scale_bounds=(0.05, 20.0))
              + WhiteKernel(1e-4, (1e-8, 1.0)))
    gp = GaussianProcessRegressor(kernel, normalize_y=False, random_state=seed, n_restarts_optimizer=restarts)
    with warnings.catch_warnings():  # a hyperparameter at its bound is expected with few points
        warnings.simplefilter("ignore", ConvergenceWarning)
        gp.fit(np.asarray(queries, dtype=np.float64), (theta - mean) / scale)
    return GPRMap(gp, mean, scale)


def gpr_experiment(spaces: dict, arm: Arm | None = None, seed: int = 0, progress=None,
                   *, n_train: int, n_test: int) -> dict:
    """Throwing errors (m) on the test grid for GPR in the DMP space and in each latent space of
    ``spaces`` ({name: LatentSpace}). Returns {space: {"errors": (49,), "test": (49, 2), ...}}."""
    arm = arm or Arm()
    spec = throw_spec()
    train_targets, test_targets = grids(n_train, n_test)
    throws = generate_throws(arm, train_targets)
    if len(throws.targets) < 10:
        raise ValueError(f"only {len(throws.targets)} of the training targets can be thrown at")
    params = spec.fit(throws.trajectories)
    sim = ThrowSimulator(arm)
    results = {}
    for name in ("dmp", *spaces):
        theta = params if name == "dmp" else spaces[name].encode(params)
        decode = (lambda x: x) if name == "dmp" else spaces[name].decode
        # where each training throw, in this representation, actually went
        queries = []
        for p, tg in zip(decode(theta), throws.targets):
            queries.append(_closest_point(sim.throw_dmp(p, spec, target=tg).ball_path, tg))
        queries = np.asarray(queries)
        gp = fit_gpr(queries, theta, seed)
        pred = decode(gp.predict(test_targets))
        refit = gp.predict(queries)  # at its own training queries
        errors = np.array([sim.throw_dmp(p, spec, target=tg).miss for p, tg in zip(pred, test_targets)])
        results[name] = {"errors": errors, "test": test_targets, "kernel": str(gp.gp.kernel_),
                         "n_train": len(throws.targets),
                         "train_fit": float(np.abs(refit - theta).max() / (np.abs(theta).max() + 1e-12))}
        if progress:
            progress(name)
    return results


TEST_BOX = ((1.65, 2.85), (0.15, 1.35))  # the 7 x 7 test targets' area (the red dashed square)


def augmentation_run(space, arm: Arm, seed: int, additions: int = 50) -> np.ndarray:
    """Algorithm 3.1 in one space ({"encode", "decode"} or None for the DMP space): GPR from four
    throws at the corners of the training area, then ``additions`` random targets in the test area,
    each thrown with the current GPR, measured and added. Returns the misses (additions,), m."""
    spec = throw_spec()
    sim = ThrowSimulator(arm)
    (d0, d1), (h0, h1) = TRAIN_BOX
    corners = np.array([[d0, h0], [d1, h0], [d0, h1], [d1, h1]])
    throws = generate_throws(arm, corners)
    if len(throws.targets) < 2:
        raise ValueError("fewer than two corner throws of the training area are executable")
    params = spec.fit(throws.trajectories)
    encode = (lambda x: x) if space is None else space.encode
    decode = (lambda x: x) if space is None else space.decode
    theta = list(encode(params))
    queries = [_closest_point(sim.throw_dmp(p, spec, target=tg).ball_path, tg)
               for p, tg in zip(decode(np.asarray(theta)), throws.targets)]
    rng = np.random.default_rng(seed)
    misses = []
    for _ in range(additions):
        gp = fit_gpr(np.asarray(queries), np.asarray(theta), seed, restarts=0)
        target = np.array([rng.uniform(*TEST_BOX[0]), rng.uniform(*TEST_BOX[1])])
        th = gp.predict(target[None])[0]
        res = sim.throw_dmp(decode(th[None])[0], spec, target=target)
        misses.append(res.miss)
        theta.append(th)
        queries.append(_closest_point(res.ball_path, target))
    return np.asarray(misses)
