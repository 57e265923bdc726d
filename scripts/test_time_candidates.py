"""Two test-time candidates for writing real digits (issue 19; docs/results.md), chosen on the real
test 3s and 5s (the digits the refinement was tuned on), with the shipped model:

    python scripts/test_time_candidates.py ../shared/data/amnist [--shift 1] [--held-out]

``--held-out`` reads the held-out digits instead (once per round of choosing, never to choose).

* **Shifted copies averaged**: the network reads each image moved by every whole-pixel shift up to
  ``--shift`` in x and in y, each prediction is moved back (a DMP of the project's unscaled form
  moves with its start and goal; its weights stay), and the parameters are averaged.
* **The better-fitting of two refined movements**: the network's movement and the class template
  of the true class (``scripts/refine_control.py``), both refined on the ink; per digit the one
  whose path lies closer to the ink (the refinement's own chamfer distance, which needs no
  trajectory) is kept. The template is given the true class, which favours it.

Each row is scored against the people's own trajectories; the paired Wilcoxon test compares it
with the network's movement, refined rows with the network's refined one (what ``eval predict``
writes).
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy import stats

from refine_control import real_test_digits, template_params  # this folder's

from dmptools.digits.render import apply_affine_image
from dmptools.evaluation.evaluate import dtw_errors, predicted_paths, refined_params, rollout_samples
from dmptools.evaluation.refine import ink_distance


def shifted(images: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """The images moved by (dx, dy) whole pixels, paper (0) filling what comes in."""
    move = np.array([[1.0, 0.0, dx], [0.0, 1.0, dy]])
    return np.stack([apply_affine_image(move, image) for image in images])


def shift_average(run, images: np.ndarray, reach: int) -> np.ndarray:
    """The network's parameters averaged over the images shifted by up to ``reach`` px, moved back."""
    layout, preds = run.spec.layout, []
    for dx in range(-reach, reach + 1):
        for dy in range(-reach, reach + 1):
            p = run.predict(shifted(images, dx, dy)).copy()
            for part in ("g", "y0"):
                p[:, layout[part]] -= (dx, dy)
            preds.append(p)
    return np.mean(preds, axis=0)


def main(source: str, reach: int, held_out: bool) -> None:
    _, run, index, images, targets, labels = real_test_digits(source, held_out)
    if run.spec.scale_forcing:
        raise SystemExit("the shift rule moves only start and goal: it needs a DMP with unscaled forcing")
    network = run.predict(images)
    template = refined_params(run, template_params(run, images, labels), images)
    refined = refined_params(run, network, images)
    average = shift_average(run, images, reach)
    rows = {"network": network, "network, refined": refined,
            f"shifts up to {reach} px averaged": average,
            f"shifts up to {reach} px averaged, refined": refined_params(run, average, images),
            "class template, refined": template}
    errors = {name: dtw_errors(predicted_paths(run, p), targets, threads=1) for name, p in rows.items()}
    closer = (ink_distance(run.spec, template, images, rollout_samples(run.spec, template))
              < ink_distance(run.spec, refined, images, rollout_samples(run.spec, refined)))
    errors["closer to the ink of the two refined"] = np.where(closer, errors["class template, refined"],
                                                              errors["network, refined"])
    what = "held-out digits" if held_out else "test 3s and 5s"
    print(f"{len(index)} {what}, DTW px (mean ± sd); paired Wilcoxon against the network's movement "
          "(refined rows: the network's refined movement):")
    for name, e in errors.items():
        base = errors["network, refined" if "refined" in name else "network"]
        p = "" if name.startswith("network") else f"  p = {stats.wilcoxon(e, base).pvalue:.2g}"
        print(f"  {name:45s} {e.mean():.3f} ± {e.std(ddof=1):.3f}{p}")
    oracle = np.minimum(errors["network, refined"], errors["class template, refined"]).mean()
    print(f"the template was the closer to the ink for {closer.mean():.1%} of the digits; the better of the "
          f"two for each digit (an oracle) would give {oracle:.3f}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("amnist", nargs="?", default="../shared/data/amnist")
    ap.add_argument("--shift", type=int, default=1, help="the largest shift, whole pixels")
    ap.add_argument("--held-out", action="store_true")
    a = ap.parse_args()
    main(a.amnist, a.shift, a.held_out)
