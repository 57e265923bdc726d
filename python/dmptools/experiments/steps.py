"""The kinds of step a reproduction is made of, each a thin call into the library.

A step function takes its configuration (references to other steps already resolved to paths)
and a fresh, empty folder, does its work there and returns a small JSON-able result. It runs in a
worker process, so everything it needs comes through ``cfg``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields
from pathlib import Path


def _settings(cls, cfg: dict):
    """The settings dataclass ``cls`` from a step's configuration, every field given there (a
    default lives in the class alone, and each one is in the step's key)."""
    return cls(**{f.name: cfg[f.name] for f in fields(cls)})


def digits(cfg: dict, out: Path) -> dict:
    """A synthetic digit dataset (``gen-data digits``)."""
    from dmptools.digits.generate import DigitSettings, generate_digits

    settings = DigitSettings.for_variant(cfg["variant"], **{k: tuple(v) if isinstance(v, list) else v
                                                            for k, v in cfg.get("settings", {}).items()})
    data = generate_digits(settings)
    data.save(out / "data.npz")
    return {"samples": len(data)}


def amnist(cfg: dict, out: Path) -> dict:
    """The a-MNIST digits (``gen-data amnist``); split "test" holds the held-out real digits."""
    from dmptools.digits.amnist import import_amnist

    shares = {"split_fractions": tuple(cfg["split_fractions"])} if "split_fractions" in cfg else {}
    options = {k: cfg[k] for k in ("train_digits_only", "split_by", "timing") if k in cfg}
    data = import_amnist(cfg["source"], image_size=cfg["image_size"], copies=cfg["copies"], **options, **shares)
    data.save(out / "data.npz")
    return {"samples": len(data)}


def judge(cfg: dict, out: Path) -> dict:
    """The legibility judge of ``dmptools eval``, trained once for every evaluation."""
    from dmptools.evaluation.legibility import judge_settings, legibility_judge

    legibility_judge(cache=out / "judge.pt")
    return {"judge": judge_settings()}


def classifier_transfer(cfg: dict, out: Path) -> dict:
    """The digit classifier trained on generated digits of one style, on real a-MNIST 3s and 5s."""
    from dmptools.evaluation.transfer import Protocol
    from dmptools.evaluation.transfer import classifier_transfer as measure

    return measure(cfg["style"], cfg["amnist"], seed=cfg["seed"], protocol=Protocol(n_per_digit=cfg["n_per_digit"]))


def train(cfg: dict, out: Path) -> dict:
    """A training run (``dmptools train``) into ``out/run``."""
    from dmptools.training.config import TrainConfig
    from dmptools.training import train as train_run

    summary = train_run(TrainConfig.from_dict(cfg), out / "run")
    return {"best_epoch": summary.get("best_epoch"), "epochs": summary.get("epochs_run"),
            "best_val_error_px": summary.get("best_val_error_px")}


def package_model(cfg: dict, out: Path) -> dict:
    """The run's best weights and config as the package ships a model (``out/<name>/``)."""
    from dmptools.training.pretrained import PRETRAINED, package_run

    return {"name": PRETRAINED, "sha256": package_run(cfg["run"], out / PRETRAINED)}


def evaluate(cfg: dict, out: Path) -> dict:
    """``dmptools eval`` of one run on one dataset split (``refine``: ``--refine`` with these settings),
    written into ``out``."""
    from dmptools.evaluation.refine import RefineSettings
    from dmptools.evaluation.report import evaluate_run

    refined = RefineSettings(**cfg["refine"]) if "refine" in cfg else None
    s = evaluate_run(cfg["run"], cfg["data"], cfg.get("split", "test"), sizes=cfg.get("sizes", ()),
                     legible=cfg.get("legible", True), threads=1, out=out, judge_cache=cfg.get("judge"),
                     refined=refined)
    return {"errors": s["errors"], "legibility": s.get("legibility"), "sizes": s.get("sizes", {}),
            **{k: s[k] for k in ("real_handwriting", "refined") if k in s}}


def compare(cfg: dict, out: Path) -> dict:
    """``dmptools eval compare``: the runs' errors on the same samples and the test between them."""
    from dmptools.evaluation.report import compare_runs

    r = compare_runs(cfg["runs"], cfg["data"], cfg.get("split", "test"), out=out, names=cfg["names"], threads=1,
                     paired=cfg.get("test") == "paired")
    return {"errors": r["errors"], "test": r["test"]}


def throwing_data(cfg: dict, out: Path) -> dict:
    """``gen-data throwing`` on the 3.4.1 grid at ``per_metre`` targets per metre."""
    from dmptools.throwing.dataset import generate_dataset

    data = generate_dataset(per_metre=cfg["per_metre"], seed=cfg["seed"], dt=cfg["dt"], release=cfg["release"])
    data.save(out / "data.npz")
    return {"throws": len(data), "targets": data.manifest["targets_asked"],
            "max_fit_error_rad": float(data.dmp_error.max())}


def throwing_latent(cfg: dict, out: Path) -> dict:
    """``throw-rl latent``: the AE, linear AE and PCA spaces and Table 3.1."""
    from dmptools.experiments.configs import Latent
    from dmptools.experiments.throwing import latent_experiment

    return latent_experiment(cfg["data"], out, _settings(Latent, cfg))


def throwing_gpr(cfg: dict, out: Path) -> dict:
    """``throw-rl gpr``: Table 3.2, each prediction thrown in MuJoCo."""
    from dmptools.experiments.configs import GPR
    from dmptools.experiments.throwing import gpr_table_experiment

    return gpr_table_experiment(cfg["latent"], out, _settings(GPR, cfg))


def throwing_rl(cfg: dict, out: Path) -> dict:
    """``throw-rl rl``: rollouts to the first hit (Fig. 3.10), sessions in this process."""
    from dmptools.experiments.configs import RL
    from dmptools.experiments.throwing import rl_experiment

    return {"summary": rl_experiment(cfg["data"], cfg["latent"], out, _settings(RL, cfg), jobs=1)}


def throwing_augment(cfg: dict, out: Path) -> dict:
    """``throw-rl augment``: incremental dataset augmentation (Fig. 3.14)."""
    from dmptools.experiments.configs import Augment
    from dmptools.experiments.throwing import augmentation_experiment

    return {"summary": augmentation_experiment(cfg["data"], cfg["latent"], out, _settings(Augment, cfg), jobs=1)}


# A step's key hashes its configuration, not its code: a kind whose results change with the same
# configuration gets a higher version here, so that its finished steps are redone, not reused.
# Kinds at version 1 are left out (their keys stay those they always had).
VERSIONS: dict[str, int] = {
    "throwing-rl": 2,  # 5614b29: a rollout that lost the ball scores the 10 m penalty, never a hit
    "evaluate": 2,     # the real-handwriting benchmark split by writing direction
}

KINDS: dict[str, Callable[[dict, Path], dict]] = {
    "digits": digits, "amnist": amnist, "judge": judge, "classifier-transfer": classifier_transfer,
    "train": train, "evaluate": evaluate, "package-model": package_model,
    "compare": compare, "throwing-data": throwing_data, "throwing-latent": throwing_latent,
    "throwing-gpr": throwing_gpr, "throwing-rl": throwing_rl, "throwing-augment": throwing_augment,
}
