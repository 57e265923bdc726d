"""The calibration of the arm's velocity limits in docs/throwing.md:

    python scripts/velocity_calibration.py 2.2 2.25 2.265 2.28 2.32 [--release continued|best] [--jobs 2]

For each factor on the PA-10's joint velocity limits (1, 2, 2 pi rad/s; ``arm.QD_SCALE`` is the
chosen one), the executable throws of the 3.4.1 grid, the rejections by reason, and the
smoothness of the releases over the grid, everything else as ``dmptools gen-data throwing``.
One process per factor, one thread each.
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor

from dmptools.throwing.throws import RELEASES


def _one(args: tuple[float, str]) -> tuple[float, int, dict, dict]:
    factor, release = args
    import torch

    torch.set_num_threads(1)
    from dmptools.throwing.arm import Arm
    from dmptools.throwing.dataset import smoothness
    from dmptools.throwing.throws import generate_throws, grid_shape, target_grid

    shape = grid_shape()
    throws = generate_throws(Arm(qd_max=(factor, 2 * factor, 2 * math.pi * factor)), target_grid(),
                             shape=shape if release == "continued" else None)
    return factor, len(throws.targets), throws.reasons, smoothness(throws, shape)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("factors", type=float, nargs="+")
    ap.add_argument("--release", choices=RELEASES, default=RELEASES[0])
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    with ProcessPoolExecutor(a.jobs) as pool:
        for factor, n, reasons, sm in pool.map(_one, [(f, a.release) for f in a.factors]):
            print(f"factor {factor:g}: {n:,} throws; rejected {reasons}; largest change {sm['largest_jump_rad']:.3f} "
                  f"rad, {sm['pairs_over_0.2_rad']} pairs over 0.2 rad", flush=True)


if __name__ == "__main__":
    main()
