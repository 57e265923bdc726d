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


def grids(n_train: int = 10, n_test: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """The n_train^2 training targets and the n_test^2 test targets in between them (3.4.3, Fig. 3.8)."""
    (d0, d1), (h0, h1) = TRAIN_BOX
    d, h = np.linspace(d0, d1, n_train), np.linspace(h0, h1, n_train)
    train = np.column_stack([g.ravel() for g in np.meshgrid(d, h)])
    mid = lambda a: (a[:-1] + a[1:]) / 2  # noqa: E731
    skip = (n_train - 1 - n_test) // 2
    dm, hm = mid(d)[skip : skip + n_test], mid(h)[skip : skip + n_test]
    test = np.column_stack([g.ravel() for g in np.meshgrid(dm, hm)])
    return train, test


def _closest_point(path: np.ndarray, target: np.ndarray) -> np.ndarray:
    i = int(np.argmin(np.linalg.norm(path - target, axis=1)))
    return path[i]


def gpr_experiment(spaces: dict, arm: Arm | None = None, seed: int = 0, progress=None) -> dict:
    """Throwing errors (m) on the test grid for GPR in the DMP space and in each latent space of
    ``spaces`` ({name: LatentSpace}). Returns {space: {"errors": (49,), "test": (49, 2), ...}}."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    arm = arm or Arm()
    spec = throw_spec()
    train_targets, test_targets = grids()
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
        mean, scale = theta.mean(0), theta.std(0) + 1e-12
        kernel = ConstantKernel(1.0) * RBF(length_scale=[0.5, 0.5]) + WhiteKernel(1e-4)
        gp = GaussianProcessRegressor(kernel, normalize_y=False, random_state=seed, n_restarts_optimizer=2)
        gp.fit(queries, (theta - mean) / scale)
        pred = decode(gp.predict(test_targets) * scale + mean)
        refit = gp.predict(queries) * scale + mean  # at its own training queries
        errors = np.array([sim.throw_dmp(p, spec, target=tg).miss for p, tg in zip(pred, test_targets)])
        results[name] = {"errors": errors, "test": test_targets, "kernel": str(gp.kernel_),
                         "n_train": len(throws.targets),
                         "train_fit": float(np.abs(refit - theta).max() / (np.abs(theta).max() + 1e-12))}
        if progress:
            progress(name)
    return results
