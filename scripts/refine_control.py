"""How much of the refinement's gain needs the network (docs/evaluation.md): the shipped model's
movements and the class templates (each fitted by a DMP over the natural family's 3 s with the
quintic schedule) refined on the ink of the same real a-MNIST test digits with the same settings,
all four scored against the people's own trajectories. The template reads no shape, but refined
on the ink it gets the shape from the image; it is given each digit's true class, which the
network must read, so the control favours it. What the refined network gains over it is what the
network adds to the ink. Last, the person's own trajectory (the dataset's DMP fit of it) refined
the same way: how far refinement moves a movement that is right to begin with, since the
annotations were drawn over the image and do not run exactly along its ink.

    python scripts/refine_control.py ../shared/data/amnist [--held-out]

Without ``--held-out`` only the test 3s and 5s (the digits refinement was tuned on).
"""

from __future__ import annotations

import sys

import numpy as np
from scipy import stats

from dmptools.digits.amnist import TRAIN_DIGITS, import_amnist
from dmptools.digits.render import sample_trajectory
from dmptools.evaluation.baseline import class_templates, template_paths
from dmptools.evaluation.evaluate import digit_frame, dtw_errors, predicted_paths, refined_params
from dmptools.training.pretrained import load_pretrained

DURATION_SAMPLES = 301  # the natural family's 3 s at dt = 0.01


def real_test_digits(source: str, held_out: bool):
    """The a-MNIST dataset, the shipped model, and the test digits' index, images, trajectories and
    labels: the held-out digits or the test 3s and 5s."""
    data = import_amnist(source, copies=1)
    test = data.indices("test")
    index = test[np.isin(data.labels[test], TRAIN_DIGITS) != held_out]
    images, targets = digit_frame(data, index)
    return data, load_pretrained(), index, images, targets, data.labels[index]


def template_params(run, images: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """DMPs of the class templates of ``labels`` on the images' ink boxes, over the family's 3 s."""
    demos = [sample_trajectory(p, DURATION_SAMPLES, run.spec.dt)
             for p in template_paths(class_templates(images.shape[1]), images, labels)]
    return run.spec.fit(np.stack(demos))


def main(source: str, held_out: bool) -> None:
    data, run, index, images, targets, labels = real_test_digits(source, held_out)
    network = run.predict(images)
    template = template_params(run, images, labels)
    rows = {}
    for name, params in (("network", network), ("class template", template),
                         ("person's trajectory", data.dmp_params[index])):
        rows[name] = dtw_errors(predicted_paths(run, params), targets, threads=1)
        refined = refined_params(run, params, images)
        rows[f"{name}, refined"] = dtw_errors(predicted_paths(run, refined), targets, threads=1)
    print(f"{len(index)} {'held-out digits' if held_out else 'test 3s and 5s'}, DTW px (mean ± sd, median):")
    for name, e in rows.items():
        print(f"  {name:30s} {e.mean():.3f} ± {e.std(ddof=1):.3f}  {np.median(e):.3f}")
    for digit in np.unique(labels):
        m = labels == digit
        print(f"  {digit}: " + "  ".join(f"{name} {e[m].mean():.3f}" for name, e in rows.items()))
    a, b = rows["network, refined"], rows["class template, refined"]
    print(f"refined network against refined template: paired Wilcoxon p = {stats.wilcoxon(a, b).pvalue:.2g}")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--held-out"]
    main(args[0] if args else "../shared/data/amnist", "--held-out" in sys.argv[1:])
