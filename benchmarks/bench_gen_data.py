"""Time to generate and fit the s-MNIST training set (20000 samples) on this machine.

Phases: drawing + rendering the samples, fitting DMPs and AL-DMPs (batched C++), writing the
file. As a baseline measured in the same run, the DMP weights of 2000 samples are also fitted
with a plain NumPy least-squares loop (np.linalg.lstsq per sample, same design matrix).

    python benchmarks/bench_gen_data.py [--n-per-digit 2000] [--out /tmp/s-mnist.npz]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from dmptools import DMP
from dmptools.digits import DigitSettings
from dmptools.digits import generate as G
from dmptools.digits.generate import assemble, assign_splits


def numpy_forcing_fit(spec: DMP, trajectories: np.ndarray) -> np.ndarray:
    """Reference: the forcing-term least squares of DMP.fit(fit_method='forcing'), sample by sample."""
    T = trajectories.shape[1]
    tau = (T - 1) * spec.dt
    x = (1 - spec.alpha_x * spec.dt / tau) ** np.arange(T - 2)
    # basis rows from the C++ rollout of unit weights would be circular; evaluate them directly
    c, h = np.array(spec.centers), np.array(spec.widths)
    e = -h * (x[:, None] - c) ** 2
    r = np.exp(np.maximum(e - e.max(1, keepdims=True), -spec.rbf_cutoff))
    phi = x[:, None] * r / r.sum(1, keepdims=True)
    out = []
    for y in trajectories:
        z = tau / spec.dt * np.diff(y, axis=0)
        f = tau / spec.dt * np.diff(z, axis=0) - spec.alpha_z * (spec.beta_z * (y[-1] - y[:-2]) - z[:-1])
        out.append(np.linalg.lstsq(phi, f, rcond=None)[0].T.reshape(-1))
    return np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n-per-digit", type=int, default=2000)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    s = DigitSettings(n_per_digit=args.n_per_digit)
    n = 10 * s.n_per_digit
    t0 = time.perf_counter()
    labels = np.repeat(np.arange(10), s.n_per_digit)
    samples = [G._sample(s, int(label), j) for j, label in enumerate(labels)]
    t1 = time.perf_counter()
    images = np.stack([im for im, _ in samples])
    trajectories = [tr for _, tr in samples]
    split = assign_splits(labels, s.split_fractions, np.random.default_rng([s.seed, 1 << 30]))
    data = assemble(images, labels, trajectories, split, {"variant": s.variant}, DMP(fit_method="trajectory"),
                    G.ALDMP())
    t2 = time.perf_counter()
    out = args.out or Path(tempfile.mkdtemp()) / "s-mnist.npz"
    data.save(out)
    t3 = time.perf_counter()
    print(f"{n} samples on this machine:")
    print(f"  draw + render      {t1 - t0:7.2f} s")
    print(f"  fit DMP + AL-DMP   {t2 - t1:7.2f} s  (batched C++, including rollouts for the fit errors)")
    print(f"  write file         {t3 - t2:7.2f} s  ({out.stat().st_size / 1e6:.0f} MB)")
    print(f"  total              {t3 - t0:7.2f} s  (target < 60 s)")
    print("max fit error per digit, px (DMP / AL-DMP):")
    print("  " + "  ".join(f"{d}: {data.dmp_error[labels == d].max():.2f} / {data.aldmp_error[labels == d].max():.2f}"
                           for d in range(10)))

    sub = np.stack(trajectories[: min(2000, n)]).astype(np.float64)
    spec = DMP(fit_method="forcing")
    t4 = time.perf_counter()
    ref = numpy_forcing_fit(spec, sub)
    t5 = time.perf_counter()
    ours = spec.fit(sub)
    t6 = time.perf_counter()
    agree = np.abs(ours[:, :50] - ref).max() / np.abs(ref).max()
    print(f"DMP weight fit of {len(sub)} samples: NumPy lstsq loop {t5 - t4:.3f} s, C++ batched {t6 - t5:.3f} s "
          f"= {(t5 - t4) / (t6 - t5):.1f}x; max relative difference {agree:.1e}")


if __name__ == "__main__":
    main()
