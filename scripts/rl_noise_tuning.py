"""The tuning of RL's exploration noise (``RL.sigma_*``) in docs/throwing.md:

    python scripts/rl_noise_tuning.py --data throwing.npz --latent latent [--factors 0.1 0.2 0.3 0.5 0.8]
        [--sessions 5] [--holder contact] [--jobs 2]

For each space and each noise factor (times the space's spread, as ``dmptools throw-rl rl``
explores), RL sessions from the figure's initial throw towards tuning targets that are not
Fig. 3.10's targets (``TUNING_TARGETS``), so that the figure is not measured on what chose its
noise. A session without a hit counts as the maximum; the factor with the fewest rollouts to the
first hit (mean over the sessions; ties: the smaller factor) is chosen per space.
"""

from __future__ import annotations

import argparse

import numpy as np

from dmptools.experiments.configs import RL
from dmptools.experiments.throwing import RL_NAMES, rl_sessions, rl_summary

TUNING_TARGETS = ((2.5, 1.0), (3.25, 1.25))  # inside Fig. 3.4's area, none of RL's targets
assert not set(TUNING_TARGETS) & set(RL().targets)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--latent", required=True)
    ap.add_argument("--factors", type=float, nargs="+", default=[0.1, 0.2, 0.3, 0.5, 0.8])
    ap.add_argument("--sessions", type=int, default=5, help="sessions per target, space and factor")
    ap.add_argument("--max-rollouts", type=int, default=RL.max_rollouts)
    ap.add_argument("--holder", default=RL.holder)
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    if a.sessions < 1 or not a.factors or min(a.factors) <= 0:
        ap.error("--sessions must be at least 1 and every factor positive")
    a.factors = sorted(set(a.factors))  # ties go to the smaller factor
    plan = [(space, f, target, 9_000_000 + 1000 * ti + r) for space in RL_NAMES for f in a.factors
            for ti, target in enumerate(TUNING_TARGETS) for r in range(a.sessions)]
    done = rl_sessions(a.data, a.latent, plan, a.max_rollouts, a.holder, a.jobs)
    print(f"holder {a.holder!r}; targets {TUNING_TARGETS}, {a.sessions} sessions each, at most {a.max_rollouts} "
          "rollouts\n\n| space | noise factor | rollouts to the first hit | sessions that hit | rollouts that lost "
          "the ball |\n|---|---|---|---|---|")
    chosen = {}
    for space in RL_NAMES:
        scores = []
        for f in a.factors:
            s = rl_summary([(hit, lost) for (sp, fa, _, _), (_, hit, lost) in zip(plan, done)
                            if sp == space and fa == f], a.max_rollouts)
            scores.append(s["rollouts_to_first_hit_mean"])
            print(f"| {RL_NAMES[space]} | {f:g} | {s['rollouts_to_first_hit_mean']:.1f} ± {s['std']:.1f} | "
                  f"{100 * s['hit_share']:.0f} % | {100 * s['lost_share']:.1f} % |")
        chosen[space] = a.factors[int(np.argmin(scores))]
    print("\nchosen: " + ", ".join(f"{RL_NAMES[k]} {v:g}" for k, v in chosen.items()))


if __name__ == "__main__":
    main()
