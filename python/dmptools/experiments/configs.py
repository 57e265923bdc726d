"""The experiments' settings: one frozen dataclass per experiment, and the scales that fill them.

A default is written once, here: the CLI (``dmptools throw-rl``), the reproduction steps and the
scales all read these classes. The chapter 3 defaults are the dissertation's (3.4, 3.5); chapter
2 has no single default, each scale sets its counts (docs/reproduce.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from dmptools.limits import check_count
from dmptools.throwing import GP_MODELS
from dmptools.throwing.sim import HOLDERS
from dmptools.throwing.throws import GRID, RELEASES, THROW_DT

SIZES = (60, 80, 120, 200, 360, 680)  # the input sizes of Tables 2.4 / 2.5


def _counts(owner: object, **limits: int) -> None:
    """Each named field a whole number from 1 to its limit: a count far beyond any experiment's
    (a billion RL sessions) is refused before work starts, not run."""
    for name, limit in limits.items():
        check_count(f"{type(owner).__name__}.{name}", getattr(owner, name), limit)


def _models(owner: object, models: tuple[str, ...]) -> None:
    """GP model names: known, at least one, none twice."""
    bad = [m for m in models if m not in GP_MODELS]
    if bad or not models or len(set(models)) != len(models):
        raise ValueError(f"{type(owner).__name__}: GP models must be distinct names from {', '.join(GP_MODELS)}, "
                         f"got {', '.join(map(str, models)) or 'none'}")


@dataclass(frozen=True)
class Training:
    """Chapter 2's training procedure (2.5.2) at a scale: epochs, parameter-loss pretraining of the
    physical losses (at most half of a run), early stopping, and the networks of Tables 2.2 / 2.3."""

    epochs: int
    pretrain: int
    patience: int = 60
    nets: tuple[str, ...] = ("imednet", "cimednet")


@dataclass(frozen=True)
class Table21:
    """Table 2.1: networks trained on s-MNIST tested on five noisy datasets of this many digits per class."""

    noise_per_digit: int


@dataclass(frozen=True)
class Table22:
    """Table 2.2: both losses on s-MNIST (and the dissertation's a-MNIST, where ``amnist_column``),
    one training per seed and cell."""

    amnist_column: bool = False
    seeds: tuple[int, ...] = (0,)


@dataclass(frozen=True)
class Table23:
    """Table 2.3: DMP and AL-DMP losses on s-MNIST(0,6,8,9) of ``per_digit`` digits per class."""

    per_digit: int
    seeds: tuple[int, ...] = (0,)


@dataclass(frozen=True)
class Backgrounds:
    """Tables 2.4 / 2.5: digits on backgrounds; CIMEDNet trained at each of ``cimednet_sizes``, the
    variable-input networks tested at each of ``eval_sizes``."""

    per_digit: int
    per_digit_0689: int
    epochs: int
    cimednet_sizes: tuple[int, ...]
    eval_sizes: tuple[int, ...] = SIZES


@dataclass(frozen=True)
class Amnist2x2:
    """Table 2.2's a-MNIST column as a 2 x 2 (split by source image or copy, human or common timing)."""

    seeds: tuple[int, ...] = (0, 1, 2)


@dataclass(frozen=True)
class Transfer:
    """The natural family's classifier transfer: generated digits per class and classifier seeds."""

    per_digit: int
    seeds: tuple[int, ...]


@dataclass(frozen=True)
class ThrowingData:
    """``gen-data throwing``: the 3.4.1 grid at ``per_metre`` targets per metre."""

    per_metre: int = GRID["per_metre"]  # 3.4.1's grid
    seed: int = 0
    dt: float = THROW_DT  # in the step's key: a dataset of another sampling is made anew
    release: str = "continued"  # one branch of release solutions over the grid (issue 23)


@dataclass(frozen=True)
class Latent:
    """Table 3.1 / Fig. 3.7: the autoencoders' training (Adam, early stopping on the validation split)."""

    epochs: int = 500
    patience: int = 50
    seed: int = 0

    def __post_init__(self):
        _counts(self, epochs=1_000_000, patience=1_000_000)


@dataclass(frozen=True)
class GPR:
    """Table 3.2: GPR on an ``n_train`` x ``n_train`` grid of targets, tested on the ``n_test`` x
    ``n_test`` in between (3.5.3.1)."""

    n_train: int = 10
    n_test: int = 7
    seed: int = 0
    # GP models (throwing.GP_MODELS); the first is checked, the others part its two choices
    models: tuple[str, ...] = ("dissertation", "shared", "per-output")
    restarts: int = 10  # random restarts of each GP's optimiser: with 2 the fit depended on the seed
    release: str = "continued"  # the training grid's releases: one branch (smooth in the target) or each one's best

    def __post_init__(self):
        _counts(self, n_train=100, n_test=100, restarts=1000)
        if self.release not in RELEASES:
            raise ValueError(f"GPR.release must be one of {', '.join(RELEASES)}, got {self.release!r}")
        object.__setattr__(self, "models", tuple(self.models))  # a list when read back from a step's JSON
        _models(self, self.models)
        if self.n_test > self.n_train - 1:
            raise ValueError(f"GPR.n_test must be below n_train (test targets lie between training targets), got "
                             f"{self.n_test} and {self.n_train}")


@dataclass(frozen=True)
class RL:
    """Fig. 3.10: reward-weighted RL, ``runs`` sessions per target and space (3.5.2.1)."""

    runs: int = 15
    max_rollouts: int = 100
    seed: int = 0  # offsets every session's seed: a replicate of the whole figure
    holder: str = "contact"  # the simulator's holder (throwing.sim.HOLDERS): "contact" can lose the ball
    # exploration noise per space, times the space's spread: the best of 0.05-1.2 on two targets that
    # are not the figure's, with the contact holder (scripts/rl_noise_tuning.py, docs/throwing.md)
    sigma_dmp: float = 0.1
    sigma_pca: float = 0.3
    sigma_ae: float = 0.8
    # (distance, height) of each target, m, like the red crosses of Fig. 3.4, each within 1.5 cm of a
    # dataset throw (scripts/rl_by_target.py --data; the earlier (3.5, 1.5) m was 18.7 cm from every one)
    targets: tuple[tuple[float, float], ...] = ((2.0, 0.5), (3.0, 1.0), (3.5, 1.0))

    def __post_init__(self):
        _counts(self, runs=10_000, max_rollouts=100_000)
        try:  # a step's JSON configuration gives lists
            if isinstance(self.targets, str) or any(isinstance(t, str) or isinstance(x, (str, bool))
                                                    for t in self.targets for x in t):
                raise TypeError
            targets = tuple((float(d), float(h)) for d, h in self.targets)
        except (TypeError, ValueError):
            targets = ()
        if not targets or not all(math.isfinite(d) and math.isfinite(h) and 0 < d <= 20 and 0 <= h <= 10
                                  for d, h in targets) or len(set(targets)) != len(targets):
            raise ValueError(f"RL.targets must be distinct (distance, height) pairs, 0 < distance <= 20 m and "
                             f"0 <= height <= 10 m, got {self.targets!r}")
        object.__setattr__(self, "targets", targets)
        if self.holder not in HOLDERS:
            raise ValueError(f"RL.holder must be one of {', '.join(HOLDERS)}, got {self.holder!r}")
        for name in ("sigma_dmp", "sigma_pca", "sigma_ae"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)
                                                and 0 < value <= 10):
                raise ValueError(f"RL.{name} must be a number in (0, 10] (times the space's spread), got {value!r}")

    @property
    def sigmas(self) -> dict[str, float]:
        """The exploration noise per space, keyed as the experiments' spaces."""
        return {"dmp": self.sigma_dmp, "pca": self.sigma_pca, "ae-tanh": self.sigma_ae}


@dataclass(frozen=True)
class Augment:
    """Fig. 3.14: incremental dataset augmentation, ``repetitions`` per space (3.5.3.2)."""

    repetitions: int = 20
    additions: int = 50
    seed: int = 0  # offsets every repetition's seed: a replicate of the whole figure
    model: str = "dissertation"  # the GP model (throwing.GP_MODELS)

    def __post_init__(self):
        _counts(self, repetitions=10_000, additions=10_000)
        _models(self, (self.model,))


@dataclass(frozen=True)
class Scale:
    """Every experiment's settings at one scale."""

    name: str
    per_digit: int                      # s-MNIST digits per class (Tables 2.1, 2.2, real handwriting)
    training: Training
    legible: bool                       # the legibility judge reads the evaluations of s-MNIST runs
    table_2_1: Table21 | None = None
    table_2_2: Table22 = Table22()
    table_2_3: Table23 | None = None
    backgrounds: Backgrounds | None = None
    amnist_2x2: Amnist2x2 = Amnist2x2()
    transfer: Transfer | None = None
    throwing: ThrowingData = ThrowingData()
    latent: Latent = Latent()
    gpr: GPR = GPR()
    rl: RL = RL()
    augment: Augment = Augment()
    throwing_seeds: tuple[int, ...] = (0,)  # the latent spaces' training seeds (chapter 3's replicates)
    augment_seeds: tuple[int, ...] | None = None  # Fig. 3.14's (None: throwing_seeds), ~50 min each

    @property
    def fig_3_14_seeds(self) -> tuple[int, ...]:
        return self.throwing_seeds if self.augment_seeds is None else self.augment_seeds

    def with_seeds(self, k: int) -> Scale:
        """The scale with ``k`` training seeds (0 .. k-1) per cell wherever an experiment has seeds."""
        if not isinstance(k, int) or k < 1:
            raise ValueError(f"seeds must be an integer >= 1, got {k!r}")
        seeds = tuple(range(k))
        return replace(self, table_2_2=replace(self.table_2_2, seeds=seeds),
                       table_2_3=self.table_2_3 and replace(self.table_2_3, seeds=seeds),
                       amnist_2x2=replace(self.amnist_2x2, seeds=seeds), throwing_seeds=seeds, augment_seeds=None)


_CH3 = dict(throwing_seeds=tuple(range(10)), augment_seeds=(0, 1, 2))  # issue 23: >= 10 latent-space seeds
SCALES: dict[str, Scale] = {
    "test": Scale("test", per_digit=12, training=Training(epochs=2, pretrain=1, nets=("cimednet",)), legible=False,
                  table_2_1=Table21(noise_per_digit=3), table_2_3=Table23(per_digit=10),
                  backgrounds=Backgrounds(per_digit=6, per_digit_0689=10, epochs=2, cimednet_sizes=(60,),
                                          eval_sizes=(60, 120)),
                  transfer=Transfer(per_digit=20, seeds=(0,)), throwing=ThrowingData(per_metre=4),
                  latent=Latent(epochs=5), gpr=GPR(n_train=4, n_test=3), rl=RL(runs=1, max_rollouts=3),
                  augment=Augment(repetitions=1, additions=3), throwing_seeds=(0, 1)),
    "demo": Scale("demo", per_digit=500, training=Training(epochs=100, pretrain=50, nets=("cimednet",)),
                  legible=True),
    "reduced": Scale("reduced", per_digit=1000, training=Training(epochs=100, pretrain=50), legible=True,
                     table_2_1=Table21(noise_per_digit=300), table_2_2=Table22(amnist_column=True, seeds=(0, 1, 2)),
                     table_2_3=Table23(per_digit=1000, seeds=(0, 1, 2)),
                     backgrounds=Backgrounds(per_digit=500, per_digit_0689=1000, epochs=40, cimednet_sizes=(60, 80)),
                     transfer=Transfer(per_digit=2000, seeds=(0, 1, 2, 3, 4)), **_CH3),
    "full": Scale("full", per_digit=2000, training=Training(epochs=1000, pretrain=100), legible=True,
                  table_2_1=Table21(noise_per_digit=300), table_2_2=Table22(amnist_column=True, seeds=(0, 1, 2)),
                  table_2_3=Table23(per_digit=5000, seeds=(0, 1, 2)),
                  backgrounds=Backgrounds(per_digit=2000, per_digit_0689=5000, epochs=1000,
                                          cimednet_sizes=(60, 80, 120)),
                  transfer=Transfer(per_digit=2000, seeds=(0, 1, 2, 3, 4)), **_CH3),
}
PUBLIC_SCALES = ("demo", "reduced", "full")  # "test" is for the test suite only
