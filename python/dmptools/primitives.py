"""DMP and normalized AL-DMP specs: constants, parameter layout, fitting and rollout (NumPy).

Notation (dissertation, section 2.1; d = n_dims, N = n_basis, B = batch). The same names are used
in ``cpp/src``, :mod:`dmptools.torch_impl` and the docs:

==========  ==============  =========  ==================================================
symbol      code            shape      meaning
==========  ==============  =========  ==================================================
y, z        ``y``, ``z``    (B, T, d)  position and scaled velocity, z = tau dy/dt (2.2)
x           ``x``           (B, T)     phase, tau dx/dt = -alpha_x x (2.3); per sample
c_k, h_k    ``centers``,    (N,)       Gaussian centers and widths of psi_k (2.5); ``h``
            ``widths``                 means the widths only
w_k         ``w``           (B, d, N)  forcing-term weights (2.4)
tau         ``tau``         (B,)       time constant (DMP); duration of the demonstration
g, y0       ``g``, ``y0``   (B, d)     goal and start
y'0         ``dy0``         (B, d)     initial derivative in normalized arc length (AL-DMP);
                                       ``dy``, ``ddy`` are always y', y'' (never d/dtau)
s           ``grid``        (B, n)     normalized arc length, 0 .. 1 (2.23)
dt / tau    ``step``        (B,)       the Euler step in phase time (AL-DMP: ``ds``)
U_k, V_k    ``U``, ``Uz``   (B, N)     unit responses of (y, z) to w_k (2.43)-(2.44)
G, G_z      ``G``, ``Gz``   (B,)       unit responses to g (2.46)-(2.47); to y0: 1 - G
d./dtau     ``x_tau``,      (B, ...)   sensitivities to tau (2.54)-(2.58)
            ``y_tau``, ...
==========  ==============  =========  ==================================================

Parameter vectors (one row per sample) are laid out as

* DMP (2.6): ``[w_1,1..w_1,N, ..., w_d,1..w_d,N, tau, g_1..g_d, y0_1..y0_d]`` (55 for d=2, N=25)
* normalized AL-DMP (2.20): ``[w (d x N, row-major), g, y0, y'0]`` (56 for d=2, N=25)

``spec.layout`` names these slices (``p[:, spec.layout["g"]]``); nothing else should spell them out.

Basis convention (as the authors' code): ``c_k = exp(-alpha_x (k-1)/(N-1))``,
``h_k = 1 / (2 sigma_k^2)`` with ``sigma_k = |c_{k+1} - c_k| / 2`` (``sigma_N = sigma_{N-1}``).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from dmptools import _core
from dmptools.arrays import as_float_array, as_lengths, batch_and_lengths
from dmptools.timing import quintic_schedule


def default_centers(n_basis: int, alpha_x: float) -> np.ndarray:
    """c_k = exp(-alpha_x (k - 1) / (N - 1)), k = 1..N: equally spaced in time for tau = duration."""
    if n_basis < 1:
        raise ValueError(f"n_basis must be >= 1, got {n_basis}")
    if n_basis == 1:
        return np.ones(1)
    return np.exp(-alpha_x * np.arange(n_basis) / (n_basis - 1))


def default_widths(centers: np.ndarray) -> np.ndarray:
    """h_k = 1 / (2 sigma_k^2), sigma_k = |c_{k+1} - c_k| / 2 (sigma_N = sigma_{N-1})."""
    c = np.asarray(centers, dtype=np.float64)
    if c.size == 1:
        return np.full(1, 2.0)
    sigma = np.abs(np.diff(c)) / 2
    sigma = np.append(sigma, sigma[-1])
    if np.any(sigma <= 0):
        raise ValueError("centers must be distinct to derive widths")
    return 1.0 / (2.0 * sigma**2)


def _positive_number(name: str, value) -> None:
    """A constant of a primitive: a real, finite, positive number (not a string or a bool)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a positive number, got {value!r} ({type(value).__name__})")
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be positive and finite, got {value}")


@dataclass(frozen=True)
class _Spec:
    """Fields shared by DMP and ALDMP. Constants are recorded with every dataset and checkpoint."""

    n_dims: int = 2
    n_basis: int = 25
    alpha_z: float = 48.0
    beta_z: float | None = None  # alpha_z / 4 (critical damping) when None
    alpha_x: float = 2.0
    centers: tuple[float, ...] | None = None
    widths: tuple[float, ...] | None = None
    rbf_cutoff: float = 50.0
    ridge: float = 1e-8  # relative Tikhonov term of the weight fit (docs/math.md)

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # frozen dataclass
        for name in ("n_dims", "n_basis"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        for name in ("alpha_z", "alpha_x", "rbf_cutoff", *(("beta_z",) if self.beta_z is not None else ())):
            _positive_number(name, getattr(self, name))
        if self.beta_z is None:
            set_("beta_z", self.alpha_z / 4.0)
        if self.centers is None:
            set_("centers", tuple(float(c) for c in default_centers(self.n_basis, self.alpha_x)))
        if len(self.centers) != self.n_basis:
            raise ValueError(f"{len(self.centers)} centers given for n_basis = {self.n_basis}")
        if self.widths is None:
            set_("widths", tuple(float(h) for h in default_widths(np.array(self.centers))))
        set_("centers", tuple(float(c) for c in self.centers))
        set_("widths", tuple(float(h) for h in self.widths))
        object.__setattr__(self, "_core_spec", self._make_core())

    def _make_core(self) -> _core.Spec:
        return _core.Spec(
            self.n_dims, list(self.centers), list(self.widths), self.alpha_z, self.beta_z,
            self.alpha_x, getattr(self, "scale_forcing", False), self.rbf_cutoff,
        )

    @property
    def core(self) -> _core.Spec:
        """The validated C++ spec handed to ``dmptools._core``."""
        return self._core_spec  # type: ignore[attr-defined]

    def to_dict(self) -> dict:
        """JSON-serialisable description (``kind`` plus every field)."""
        return {"kind": type(self).__name__, **dataclasses.asdict(self)}

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    @classmethod
    def from_dict(cls, d: dict) -> "DMP | ALDMP":
        """Inverse of :meth:`to_dict`; rejects unknown kinds and fields with a clear error.
        ``DMP.from_dict`` accepts only a DMP, ``ALDMP.from_dict`` only an ALDMP."""
        kinds = {c.__name__: c for c in _Spec.__subclasses__()}
        if not isinstance(d, dict):
            raise ValueError(f"a primitive spec is a JSON object, got {type(d).__name__}")
        d = dict(d)
        kind = d.pop("kind", None)
        if kind not in kinds:
            raise ValueError(f"unknown primitive kind {kind!r}, expected one of {sorted(kinds)}")
        if not issubclass(kinds[kind], cls):
            raise ValueError(f"the spec describes a {kind}, not a {cls.__name__}")
        cls = kinds[kind]
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"unknown {kind} fields: {sorted(unknown)}")
        for key in ("centers", "widths"):
            if d.get(key) is not None:
                d[key] = tuple(d[key])
        return cls(**d)

    def _pack(self, **parts) -> np.ndarray:
        """The parts named by ``layout`` -> params (B, P); w (B, d, N) sets B, the others must match."""
        d, N = self.n_dims, self.n_basis
        w = np.shape(parts["w"])
        if len(w) != 3 or w[1:] != (d, N):
            raise ValueError(f"{type(self).__name__}.pack: w must have shape (batch, {d}, {N}), got {w}")
        B = w[0]
        out = np.empty((B, self.n_params))
        for name, sl in self.layout.items():
            shape = {"w": (B, d, N), "tau": (B,)}.get(name, (B, d))
            if np.shape(parts[name]) != shape:
                raise ValueError(f"{type(self).__name__}.pack: {name} must have shape {shape}, "
                                 f"got {np.shape(parts[name])}")
            out[:, sl] = np.reshape(np.asarray(parts[name], dtype=np.float64), (B, -1))
        return out

    def _params(self, params, n_params: int) -> tuple[np.ndarray, bool]:
        p = as_float_array(params, "params")
        single = p.ndim == 1
        p = p[None] if single else p
        if p.ndim != 2 or p.shape[1] != n_params:
            raise ValueError(f"params must have shape (batch, {n_params}) or ({n_params},), got {np.shape(params)}")
        return p, single


@dataclass(frozen=True)
class DMP(_Spec):
    """Dynamic movement primitive (2.1)-(2.5), integrated with explicit Euler at step ``dt``.

    ``scale_forcing=False`` (default) uses ``tau dz = alpha_z (beta_z (g - y) - z) + F(x)``, as
    the authors' code does; ``True`` multiplies F by ``diag(g - y0)`` as written in (2.1). The
    unscaled form is the default because the scaled one cannot represent a curve whose goal
    equals its start in some dimension (digits 0 and 8): there F vanishes whatever w is.
    """

    dt: float = 0.01
    scale_forcing: bool = False
    goal_floor: float = 0.01  # scaled form: fit regularised where |g - y0| < goal_floor * extent
    fit_method: str = "forcing"  # "forcing" (the analogue of 2.26) or "trajectory" (minimises 2.36)

    def __post_init__(self):
        _positive_number("dt", self.dt)
        if self.fit_method not in ("forcing", "trajectory"):
            raise ValueError(f"fit_method must be 'forcing' or 'trajectory', got {self.fit_method!r}")
        super().__post_init__()

    @property
    def n_params(self) -> int:
        return self.n_dims * self.n_basis + 1 + 2 * self.n_dims

    @property
    def tau_index(self) -> int:
        """Position of tau in the parameter vector (after the weights)."""
        return self.n_dims * self.n_basis

    @property
    def min_demo_samples(self) -> int:
        """The fewest samples a demonstration needs: tau = (T - 1) dt must exceed the explicit
        Euler stability limit alpha_z dt / 4, or the rollout diverges after the last sample
        (14 for alpha_z = 48, whatever dt). :meth:`fit` refuses shorter ones."""
        return self.core.min_demo_samples

    @property
    def layout(self) -> dict[str, slice]:
        """Where each part sits in a parameter vector: w (flattened d x N, row-major), tau, g, y0."""
        d, o = self.n_dims, self.n_dims * self.n_basis
        return {"w": slice(0, o), "tau": slice(o, o + 1), "g": slice(o + 1, o + 1 + d),
                "y0": slice(o + 1 + d, o + 1 + 2 * d)}

    def pack(self, w, tau, g, y0) -> np.ndarray:
        """w (B, d, N), tau (B,), g (B, d), y0 (B, d) -> params (B, P)."""
        return self._pack(w=w, tau=tau, g=g, y0=y0)

    def unpack(self, params) -> dict[str, np.ndarray]:
        """params (B, P) -> dict with w (B, d, N), tau (B,), g (B, d), y0 (B, d)."""
        p, _ = self._params(params, self.n_params)
        parts = {name: p[:, sl] for name, sl in self.layout.items()}
        parts["w"] = parts["w"].reshape(-1, self.n_dims, self.n_basis)
        parts["tau"] = parts["tau"][:, 0]
        return parts

    def fit(self, demos, lengths=None, threads: int = 0) -> np.ndarray:
        """Fits params (B, P) to demonstrations sampled every ``dt``.

        ``demos`` is a padded (B, T, d) array with optional ``lengths`` (B,), or a list of
        (T_j, d) arrays. tau = (T_j - 1) dt, y0 and g are the first and last samples, and the
        weights solve the least-squares problem of (2.1) with forward-difference derivatives.
        With ``fit_method="trajectory"`` the weights instead minimise the trajectory loss (2.36)
        of the rollout directly. The rollout starts at rest (z_0 = 0): demonstrations should too
        (y_1 = y_0), or the start is reproduced only approximately. Demonstrations shorter than
        :attr:`min_demo_samples` are refused (their rollout would diverge).
        """
        demos, lengths = batch_and_lengths(demos, lengths, "demos", self.n_dims)
        return _core.dmp_fit(self.core, demos, lengths, self.dt, self.ridge, self.goal_floor,
                             self.fit_method == "trajectory", threads)

    def diverged(self, b: int, tau: float, n_steps: int) -> ValueError:
        """The error for a rollout of params[b] that left the floating-point range (explicit Euler
        past its stability limit)."""
        return ValueError(f"the rollout of params[{b}] diverged over {n_steps} samples: tau = {tau:.3g} s, and "
                          f"explicit Euler is stable only for tau > alpha_z dt / 4 = {self.alpha_z * self.dt / 4:.3g} "
                          "s; integrate fewer samples or give a larger tau")

    def rollout(self, params, n_steps: int, derivatives: bool = False, threads: int = 0):
        """Integrates params (B, P) or (P,) for ``n_steps`` samples t_i = i dt.

        Returns y (B, n_steps, d), or (y, dy/dt, d2y/dt2) with ``derivatives=True``.
        """
        p, single = self._params(params, self.n_params)
        if not isinstance(n_steps, (int, np.integer)):
            raise TypeError(f"n_steps must be an integer, got {n_steps!r}")
        out = _core.dmp_rollout(self.core, p, int(n_steps), self.dt, derivatives, threads)
        y = out[0] if derivatives else out
        if not np.isfinite(y).all():  # explicit Euler past its stability limit: an error, not inf
            b = int(np.flatnonzero(~np.isfinite(y).all(axis=(1, 2)))[0])
            raise self.diverged(b, float(p[b, self.tau_index]), n_steps)
        if single:
            out = tuple(o[0] for o in out) if derivatives else out[0]
        return out


class ALDMPFit(NamedTuple):
    """Result of :meth:`ALDMP.fit`; arrays are zero-padded past ``lengths``."""

    params: np.ndarray      # (B, P)
    points: np.ndarray      # (B, n, d): the demonstration with repeated points removed
    grid: np.ndarray        # (B, n): normalized arc length s_i (2.23)
    dy: np.ndarray          # (B, n, d): y'_i (2.24)
    ddy: np.ndarray         # (B, n, d): y''_i (2.25)
    arc_length: np.ndarray  # (B,): L (2.22)
    lengths: np.ndarray     # (B,): points kept per sample


@dataclass(frozen=True)
class ALDMP(_Spec):
    """Normalized arc-length DMP (2.17)-(2.19): a path y(s) over normalized arc length s in [0, 1].

    Integrated with explicit Euler on any non-decreasing grid of s starting at 0.
    """

    rel_tol: float = 1e-9  # points closer than rel_tol * max(L, max|y|) to the previous one are merged

    @property
    def n_params(self) -> int:
        return self.n_dims * self.n_basis + 3 * self.n_dims

    @property
    def layout(self) -> dict[str, slice]:
        """Where each part sits in a parameter vector: w (flattened d x N, row-major), g, y0, y'0."""
        d, o = self.n_dims, self.n_dims * self.n_basis
        return {"w": slice(0, o), "g": slice(o, o + d), "y0": slice(o + d, o + 2 * d),
                "dy0": slice(o + 2 * d, o + 3 * d)}

    def pack(self, w, g, y0, dy0) -> np.ndarray:
        """w (B, d, N), g, y0, dy0 (B, d) -> params (B, P)."""
        return self._pack(w=w, g=g, y0=y0, dy0=dy0)

    def unpack(self, params) -> dict[str, np.ndarray]:
        """params (B, P) -> dict with w (B, d, N), g, y0, dy0 (B, d)."""
        p, _ = self._params(params, self.n_params)
        parts = {name: p[:, sl] for name, sl in self.layout.items()}
        parts["w"] = parts["w"].reshape(-1, self.n_dims, self.n_basis)
        return parts

    def fit(self, paths, lengths=None, threads: int = 0) -> ALDMPFit:
        """Estimates normalized AL-DMPs from point sequences (2.22)-(2.26).

        ``paths`` is a padded (B, n, d) array with optional lengths, or a list of (n_j, d) arrays.
        """
        paths, lengths = batch_and_lengths(paths, lengths, "paths", self.n_dims)
        return ALDMPFit(*_core.aldmp_fit(self.core, paths, lengths, self.ridge, self.rel_tol, threads))

    def rollout(self, params, grid, lengths=None, derivatives: bool = False, threads: int = 0):
        """Integrates params (B, P) on grids (B, n) (or one shared grid (n,)) of normalized arc length.

        Returns y (B, n, d), or (y, y', y'') with ``derivatives=True``; rows past lengths are 0.
        """
        p, single = self._params(params, self.n_params)
        grid = as_float_array(grid, "grid", p.dtype)
        if grid.ndim == 1:
            grid = np.ascontiguousarray(np.broadcast_to(grid, (p.shape[0], grid.shape[0])))
        lengths = as_lengths(lengths, p.shape[0], grid.shape[1])
        out = _core.aldmp_rollout(self.core, p, grid, lengths, derivatives, threads)
        if single:
            out = tuple(o[0] for o in out) if derivatives else out[0]
        return out

    def basis_matrix(self, grid, dtype=np.float64) -> np.ndarray:
        """A (n, N + 3) with y_l(s_i) = A[i] . [w_l, g_l, y0_l, y'0_l]: the path is affine in the params."""
        return _core.aldmp_basis_matrix(self.core, as_float_array(grid, "grid", dtype))

    def execute(self, params, duration: float, dt: float) -> tuple[np.ndarray, ...]:
        """Executes params (P,) in ``duration`` seconds with the quintic schedule of 2.1.5.

        Returns t (n,), y, dy/dt, d2y/dt2 (n, d), from (2.27)-(2.29).
        """
        p, single = self._params(params, self.n_params)
        if not single and p.shape[0] != 1:
            raise ValueError("execute takes one parameter vector")
        t, s, sd, sdd = quintic_schedule(duration, dt)
        y, dy, ddy = self.rollout(p[0], s, derivatives=True)
        return t, y, dy * sd[:, None], ddy * sd[:, None] ** 2 + dy * sdd[:, None]
