"""Figures of a throwing dataset, like Fig. 3.4 (targets, hand paths, ball flights) and Fig. 3.5
(joint positions and velocities with their limits)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from dmptools.fileio import save_figure
from dmptools.throwing.ballistics import flight
from dmptools.throwing.dataset import ThrowingDataset
from dmptools.throwing.trajectory import throw_polynomial


def write_dataset_figure(data: ThrowingDataset, path: str | os.PathLike, examples: int = 6) -> Path:
    """PNG with the executable targets, a few hand paths and ball flights, and their joint profiles."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    arm = data.arm
    fig = Figure(figsize=(14, 5), dpi=100)
    ax, axq, axv = fig.subplots(1, 3, gridspec_kw={"width_ratios": [2, 1, 1]})
    ax.scatter(data.targets[:, 0], data.targets[:, 1], s=1, c="tab:blue", label=f"{len(data)} executable targets")
    pick = np.linspace(0, len(data) - 1, examples).astype(int)
    for k, j in enumerate(pick):
        t = np.arange(0, data.t_end[j] + 1e-9, 0.005)
        y, yd, _ = throw_polynomial(data.q_release[j], data.qd_release[j], data.t_release[j], data.t_end[j], t)
        hand = arm.fk(y)
        ax.plot(hand[:, 0], hand[:, 1], "-", color="tab:red", lw=1.5, label="hand" if k == 0 else None)
        p_r = arm.fk(data.q_release[j])
        v_r = arm.jacobian(data.q_release[j]) @ data.qd_release[j]
        t_hit = (data.targets[j, 0] - p_r[0]) / v_r[0]
        ball = flight(p_r, v_r, np.linspace(0, t_hit, 100))
        ax.plot(ball[:, 0], ball[:, 1], ":", color="tab:green", lw=1.2, label="ball" if k == 0 else None)
        links = arm.joints(y[0])
        ax.plot(links[:, 0], links[:, 1], "-", color="0.5", lw=1)
        tt = np.arange(len(y)) * 0.005
        for i, c in enumerate(("tab:blue", "tab:orange", "tab:green")):
            axq.plot(tt, y[:, i], color=c, lw=1, label=f"joint {i + 1}" if k == 0 else None)
            axv.plot(tt, yd[:, i], color=c, lw=1)
    for i, c in enumerate(("tab:blue", "tab:orange", "tab:green")):
        for lim in (arm.q_min[i], arm.q_max[i]):
            axq.axhline(lim, color=c, ls="--", lw=0.8)
        for lim in (-arm.qd_max[i], arm.qd_max[i]):
            axv.axhline(lim, color=c, ls="--", lw=0.8)
    ax.set(xlabel="distance, m", ylabel="height, m", aspect="equal", title="targets, hand paths, ball flights")
    axq.set(xlabel="t, s", ylabel="joint angle, rad", title="joint positions (limits dashed)")
    axv.set(xlabel="t, s", ylabel="joint velocity, rad/s", title="joint velocities")
    ax.legend(fontsize=8, loc="upper left")
    axq.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)
