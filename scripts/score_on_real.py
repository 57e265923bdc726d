"""Training candidates for writing real digits (issue 19; docs/results.md), scored on the real test
3s and 5s, the only real digits that may be tuned on: per run its generated validation error (the
best epoch's, from summary.json), and the DTW of its movements and of its movements refined on the
ink against the people's own trajectories; runs given after ``--against`` are the baseline, paired
with the candidates by position (the same training seed), by a paired t-test over the runs.

    python scripts/score_on_real.py ../shared/data/amnist RUN... [--against RUN...] [--held-out]

``--held-out`` scores the held-out digits instead (once per round, never to choose).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from refine_control import real_test_digits  # this folder's
from scipy import stats

from dmptools.evaluation.evaluate import dtw_errors, predicted_paths, refined_params
from dmptools.training import load_run


def validation_error(run_dir: str) -> float:
    """The generated validation error, px, of the run's best epoch (its summary.json)."""
    return float(json.loads((Path(run_dir) / "summary.json").read_text())["best_val_error_px"])


def score(run_dir: str, images: np.ndarray, targets: list) -> tuple[float, float, float]:
    """(validation error, DTW of the movements, DTW refined), px."""
    run = load_run(run_dir)
    params = run.predict(images)
    written = dtw_errors(predicted_paths(run, params), targets, threads=1).mean()
    refined = dtw_errors(predicted_paths(run, refined_params(run, params, images)), targets, threads=1).mean()
    return validation_error(run_dir), float(written), float(refined)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("amnist")
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--against", nargs="*", default=[])
    ap.add_argument("--held-out", action="store_true")
    a = ap.parse_args()
    if a.against and len(a.against) != len(a.runs):
        ap.error("--against takes one baseline run per candidate run (the same seeds, in the same order)")
    _, _, _, images, targets, _ = real_test_digits(a.amnist, a.held_out)
    what = "held-out digits" if a.held_out else "test 3s and 5s"
    names = ("generated validation", f"{what}, network", f"{what}, refined")
    rows = {}
    for run_dir in [*a.runs, *a.against]:
        rows[run_dir] = score(run_dir, images, targets)
        print(f"{run_dir}: " + ", ".join(f"{n} {v:.3f} px" for n, v in zip(names, rows[run_dir])), flush=True)
    cand = np.array([rows[r] for r in a.runs])
    print("candidates, mean: " + ", ".join(f"{n} {v:.3f}" for n, v in zip(names, cand.mean(0))))
    if a.against:
        base = np.array([rows[r] for r in a.against])
        print("baseline, mean:   " + ", ".join(f"{n} {v:.3f}" for n, v in zip(names, base.mean(0))))
        if len(a.runs) > 1:
            for k, n in enumerate(names):
                t = stats.ttest_rel(cand[:, k], base[:, k])
                print(f"  {n}: {cand[:, k].mean() - base[:, k].mean():+.3f} px, paired t({len(a.runs) - 1}) = "
                      f"{t.statistic:.2f}, p = {t.pvalue:.2g}")


if __name__ == "__main__":
    main()
