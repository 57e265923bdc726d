"""Statistical generalisation by Gaussian process regression (3.2.2, 3.3.2, 3.4.3, 3.5.3.1).

Training set: throws at a 10 x 10 grid of targets (distance 1.5-3 m, height 0-1.5 m), each encoded
as a DMP and, for the latent spaces, projected onto them; every training throw is executed in
simulation in its representation and its query point is where its ball actually passed closest to
the intended target (3.4.3: "slightly different for each representation"). GPR maps query points
to the representation's parameters. Test: the 7 x 7 targets in between the training targets, away
from the edge, each predicted, decoded and executed.

Three GP models (``GP_MODELS``), all scikit-learn with hyperparameters by maximum likelihood:

- ``dissertation`` (the default): one GP per parameter (3.2.2: "theta_k is one of the parameters"),
  each with its own hyperparameters and the additive kernel (3.13)
  sigma_f^2 sum_i exp(-(q_i - q'_i)^2 / (2 l_i^2)) plus noise sigma_n^2;
- ``shared``: one GP for all parameters, a constant times an anisotropic RBF (a product over the
  query dimensions) plus white noise;
- ``per-output``: one GP per parameter, as ``dissertation``, with the kernel of ``shared``: the
  usual squared exponential, sigma_f^2 exp(-sum_i (q_i - q'_i)^2 / (2 l_i^2)), which (3.13) may
  mean with its sum misplaced. Between them the three models part the two choices (one GP or one
  per parameter; an additive or a product kernel), each varied alone.

Outputs are standardised in all three (the mean subtracted as in 3.2.2, divided by the spread so that
one set of hyperparameter bounds fits every parameter).
"""

from __future__ import annotations

import warnings

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import (RBF, ConstantKernel, Hyperparameter, Kernel, StationaryKernelMixin,
                                              WhiteKernel)

from dmptools.throwing import GP_MODELS
from dmptools.throwing.arm import Arm
from dmptools.throwing.dataset import throw_spec
from dmptools.throwing.sim import ThrowSimulator
from dmptools.throwing.throws import RELEASES, generate_throws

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


class AdditiveRBF(StationaryKernelMixin, Kernel):
    """The kernel (3.13) without sigma_f: sum_i exp(-(q_i - q'_i)^2 / (2 l_i^2)), an RBF per query
    dimension, summed (scikit-learn's anisotropic RBF is their product)."""

    def __init__(self, length_scale=(0.5, 0.5), length_scale_bounds=(0.05, 20.0)):
        self.length_scale = length_scale
        self.length_scale_bounds = length_scale_bounds

    @property
    def hyperparameter_length_scale(self) -> Hyperparameter:
        return Hyperparameter("length_scale", "numeric", self.length_scale_bounds, len(self.length_scale))

    def __call__(self, X, Y=None, eval_gradient=False):
        X = np.atleast_2d(X)
        length = np.asarray(self.length_scale, dtype=np.float64)
        if X.shape[1] != len(length):
            raise ValueError(f"AdditiveRBF has {len(length)} length scales for {X.shape[1]} query dimensions")
        if Y is not None and eval_gradient:
            raise ValueError("the gradient is only defined when Y is None")
        Y = X if Y is None else np.atleast_2d(Y)
        d2 = (X[:, None, :] - Y[None, :, :]) ** 2 / length**2  # (n, m, D_q)
        terms = np.exp(-0.5 * d2)
        if not eval_gradient:
            return terms.sum(-1)
        return terms.sum(-1), terms * d2  # d/d log(l_i) of term i: exp(-d2/2) * d2

    def diag(self, X) -> np.ndarray:
        return np.full(np.atleast_2d(X).shape[0], float(len(self.length_scale)))

    def __repr__(self) -> str:
        return f"AdditiveRBF(length_scale=[{', '.join(f'{x:.3g}' for x in np.ravel(self.length_scale))}])"


class GPRMap:
    """Query points (n, 2) -> parameters (n, k): the standardised outputs predicted by one GP
    (``shared``) or by one GP per output column (``dissertation``, ``per-output``)."""

    def __init__(self, gps: list, mean: np.ndarray, scale: np.ndarray, model: str):
        self.gps, self.mean, self.scale, self.model = gps, mean, scale, model

    def predict(self, queries) -> np.ndarray:
        q = np.asarray(queries, dtype=np.float64)
        z = self.gps[0].predict(q) if self.model == "shared" else np.column_stack([g.predict(q) for g in self.gps])
        return z.reshape(len(q), -1) * self.scale + self.mean

    @property
    def kernel(self) -> str:
        """The fitted kernel(s): the one shared, or each output's, as text."""
        return "; ".join(str(g.kernel_) for g in self.gps)


def fit_gpr(queries: np.ndarray, theta: np.ndarray, seed: int = 0, restarts: int = 10,
            model: str = "dissertation") -> GPRMap:
    """GPR (3.12) from queries (n, 2) to parameters (n, k) with the GP ``model`` of ``GP_MODELS``,
    hyperparameters by maximum likelihood (``restarts`` random restarts of the optimiser)."""
    if model not in GP_MODELS:
        raise ValueError(f"unknown GP model {model!r}: choose one of {', '.join(GP_MODELS)}")
    queries, theta = np.asarray(queries, dtype=np.float64), np.asarray(theta, dtype=np.float64)
    mean, scale = theta.mean(0), theta.std(0) + 1e-9 * (np.abs(theta).max() + 1.0)
    z = (theta - mean) / scale
    dims = queries.shape[1]
    # bounds in metres and standardised units: with a handful of throws the likelihood is flat
    if model in ("shared", "per-output"):
        kernel = (ConstantKernel(1.0, (1e-2, 1e2)) * RBF(length_scale=[0.5] * dims, length_scale_bounds=(0.05, 20.0))
                  + WhiteKernel(1e-4, (1e-8, 1.0)))
        columns = [z] if model == "shared" else [z[:, j] for j in range(z.shape[1])]
    else:
        kernel = (ConstantKernel(1.0 / dims, (1e-3, 1e2)) * AdditiveRBF(length_scale=[0.5] * dims)
                  + WhiteKernel(1e-4, (1e-8, 1.0)))
        columns = [z[:, j] for j in range(z.shape[1])]
    gps = []
    with warnings.catch_warnings():  # a hyperparameter at its bound is expected with few points
        warnings.simplefilter("ignore", ConvergenceWarning)
        for y in columns:
            gp = GaussianProcessRegressor(kernel, normalize_y=False, random_state=seed, n_restarts_optimizer=restarts)
            gps.append(gp.fit(queries, y))
    return GPRMap(gps, mean, scale, model)


def gpr_experiment(spaces: dict, arm: Arm | None = None, seed: int = 0, progress=None,
                   *, n_train: int, n_test: int, models: tuple[str, ...] = ("dissertation",),
                   restarts: int = 10, release: str = "continued") -> dict:
    """Throwing errors (m) on the test grid for GPR in the DMP space and in each latent space of
    ``spaces`` ({name: LatentSpace}), for each GP model of ``models`` (fitted to the same training
    throws, whose releases follow one branch over the grid, ``release="continued"``, or are each
    target's best minimum, "best"). Returns {model: {space: {"errors": (49,), "test": (49, 2), ...}}}."""
    for m in models:
        if m not in GP_MODELS:
            raise ValueError(f"unknown GP model {m!r}: choose from {', '.join(GP_MODELS)}")
    arm = arm or Arm()
    spec = throw_spec()
    train_targets, test_targets = grids(n_train, n_test)
    if release not in RELEASES:
        raise ValueError(f"release must be one of {', '.join(RELEASES)}, got {release!r}")
    throws = generate_throws(arm, train_targets, shape=(n_train, n_train) if release == "continued" else None)
    if len(throws.targets) < 10:
        raise ValueError(f"only {len(throws.targets)} of the training targets can be thrown at")
    params = spec.fit(throws.trajectories)
    sim = ThrowSimulator(arm)
    results: dict = {m: {} for m in models}
    for name in ("dmp", *spaces):
        theta = params if name == "dmp" else spaces[name].encode(params)
        decode = (lambda x: x) if name == "dmp" else spaces[name].decode
        # where each training throw, in this representation, actually went
        queries = []
        for p, tg in zip(decode(theta), throws.targets):
            queries.append(_closest_point(sim.throw_dmp(p, spec, target=tg).ball_path, tg))
        queries = np.asarray(queries)
        for m in models:
            gp = fit_gpr(queries, theta, seed, restarts=restarts, model=m)
            pred = decode(gp.predict(test_targets))
            refit = gp.predict(queries)  # at its own training queries
            errors = np.array([sim.throw_dmp(p, spec, target=tg).miss for p, tg in zip(pred, test_targets)])
            results[m][name] = {"errors": errors, "test": test_targets, "kernel": gp.kernel,
                                "n_train": len(throws.targets),
                                "train_fit": float(np.abs(refit - theta).max() / (np.abs(theta).max() + 1e-12))}
        if progress:
            progress(name)
    return results


TEST_BOX = ((1.65, 2.85), (0.15, 1.35))  # the 7 x 7 test targets' area (the red dashed square)


def augmentation_run(space, arm: Arm, seed: int, additions: int = 50, model: str = "dissertation") -> np.ndarray:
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
        gp = fit_gpr(np.asarray(queries), np.asarray(theta), seed, restarts=0, model=model)
        target = np.array([rng.uniform(*TEST_BOX[0]), rng.uniform(*TEST_BOX[1])])
        th = gp.predict(target[None])[0]
        res = sim.throw_dmp(decode(th[None])[0], spec, target=target)
        misses.append(res.miss)
        theta.append(th)
        queries.append(_closest_point(res.ball_path, target))
    return np.asarray(misses)
