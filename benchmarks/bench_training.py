"""Seconds per training epoch on the 14,000 training samples of s-MNIST (batch 128, Adam).

    python benchmarks/bench_training.py [--data datasets/s-mnist.npz] [--batches 30] [--threads 1,2]

1. CIMEDNet with the DMP parameter loss (2.35) against the trajectory loss (2.36), same batches,
   alternating, best of ``--repeats``: the physical loss should add at most 15 %.
2. Every architecture at 40 x 40 px (trajectory loss), VIMEDNet at 80 x 80 px (digits composited
   onto training backgrounds, compositing timed separately), and the conv-heavy VIMEDNet
   alternative of the same parameter count, on 1 and 2 threads.

An epoch is timed over ``--batches`` batches (after two warm-up batches) and scaled to the
epoch's 110 batches (``--batches 0``: whole epochs). The dataset is generated if missing.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from dmptools import nets
from dmptools.digits import DigitSettings, generate_digits, load_dataset
from dmptools.digits.backgrounds import background_bank, composite
from dmptools.nets.architectures import MotionNet, VIMEDNet
from dmptools.training.data import TrainingData, translate_params
from dmptools.training.losses import sample_losses

HEAVY_VIMEDNET = {"channels": (32, 176, 250), "wide": 282, "kernel_sizes": (5, 5, 3, 3)}  # 642,260 parameters too


def vimednet_heavy(spec) -> MotionNet:
    return MotionNet("vimednet-heavy", VIMEDNet(spec.n_params, **HEAVY_VIMEDNET), nets.head_for(spec), 80, True)


def epoch_seconds(model, split, spec, kind: str, n_batches: int, batch_size: int = 128, seed: int = 0) -> float:
    """Seconds for one epoch of forward, loss, backward and Adam step over ``split``."""
    model.head.fit(split.params.double())
    opt = torch.optim.Adam(model.parameters(), lr=5e-4)
    perm = torch.randperm(len(split), generator=torch.Generator().manual_seed(seed))
    batches = list(perm.split(batch_size))
    timed = batches if n_batches <= 0 else batches[2 : 2 + n_batches]
    model.train()

    def step(idx):
        b = split.take(idx)
        loss = sample_losses(kind, model(b.images), b, spec, model.head).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    for idx in batches[:2]:
        step(idx)
    t0 = time.perf_counter()
    for idx in timed:
        step(idx)
    return (time.perf_counter() - t0) * len(batches) / len(timed)


def composited(td: TrainingData, size: int, seed: int = 0):
    """The training split pasted onto ``size`` px training backgrounds, and the seconds it took."""
    bank = background_bank("train", size)
    t0 = time.perf_counter()
    images, offsets = composite(td.train.images.numpy(), bank, np.random.default_rng(seed))
    seconds = time.perf_counter() - t0
    params = translate_params(td.train.params.numpy(), offsets, td.spec)
    points = td.train.points + torch.as_tensor(offsets, dtype=torch.float32)[:, None, :]
    split = type(td.train)(td.train.index, td.train.labels, torch.as_tensor(images),
                           torch.as_tensor(params, dtype=torch.float32), points, td.train.lengths, None)
    return split, seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=Path("datasets/s-mnist.npz"))
    ap.add_argument("--batches", type=int, default=30, help="batches timed per epoch (0: all)")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of the loss comparison (best taken)")
    ap.add_argument("--threads", default="1,2")
    args = ap.parse_args()
    if not args.data.is_file():
        print(f"generating {args.data} (20000 s-MNIST samples) ...", flush=True)
        generate_digits(DigitSettings()).save(args.data)
    data = load_dataset(args.data)
    td = TrainingData(data, "dmp")
    spec = td.spec
    print(f"{len(td.train)} training samples, batch 128, torch {torch.__version__}, "
          f"{'all' if args.batches <= 0 else args.batches} batches timed per epoch\n")

    torch.set_num_threads(1)
    torch.manual_seed(0)
    model = nets.build("cimednet")
    best = {"parameter": np.inf, "trajectory": np.inf}
    for _ in range(args.repeats):
        for kind in best:
            best[kind] = min(best[kind], epoch_seconds(model, td.train, spec, kind, args.batches))
    ratio = best["trajectory"] / best["parameter"]
    print("## CIMEDNet, 1 thread: parameter loss (2.35) vs trajectory loss (2.36)\n")
    print("| loss | s / epoch |\n|---|---|")
    print(f"| parameter (2.35) | {best['parameter']:.2f} |\n| trajectory (2.36) | {best['trajectory']:.2f} |")
    print(f"\ntrajectory / parameter = {ratio:.3f} (+{100 * (ratio - 1):.1f} %; target <= +15 %)\n", flush=True)

    bg, comp_s = composited(td, 80)
    threads = [int(t) for t in args.threads.split(",")]
    print("## Seconds per epoch, trajectory loss\n")
    print("| network | input | parameters | " + " | ".join(f"{t} thread{'s' * (t > 1)}" for t in threads)
          + " | speed-up |")
    print("|---|---|---|" + "---|" * (len(threads) + 1))
    configs = [(name, 40) for name in nets.NAMES] + [("vimednet", 80), ("vimednet-heavy", 80)]
    results = {}
    for name, size in configs:
        torch.manual_seed(0)
        model = vimednet_heavy(spec) if name == "vimednet-heavy" else nets.build(name, image_size=size)
        split = td.train if size == 40 else bg
        secs = []
        for t in threads:
            torch.set_num_threads(t)
            secs.append(epoch_seconds(model, split, spec, "trajectory", args.batches))
        results[(name, size)] = secs
        print(f"| {name} | {size} x {size} | {nets.n_trainable(model):,} | " + " | ".join(f"{s:.2f}" for s in secs)
              + f" | {secs[0] / secs[-1]:.2f}x |", flush=True)
    heavy, narrow = results[("vimednet-heavy", 80)][0], results[("vimednet", 80)][0]
    print(f"\nconv-heavy / default VIMEDNet at 80 x 80, 1 thread: {heavy / narrow:.1f}x slower")
    print(f"compositing 14,000 digits onto 80 x 80 backgrounds (once per epoch): {comp_s:.2f} s")


if __name__ == "__main__":
    main()
