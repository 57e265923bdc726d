"""Training curves (like Fig. 2.18): losses per epoch, and the validation error in pixels."""

from __future__ import annotations

from pathlib import Path

from dmptools.fileio import save_figure


def write_loss_plot(rows: list[dict], path: Path, title: str = "") -> Path:
    """Training (solid) and validation (dashed) loss on a log scale, one colour per loss, beside
    the validation error in px; written atomically as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4), dpi=100)
    ax_loss, ax_err = fig.subplots(1, 2)
    colours = {"parameter": "tab:blue", "trajectory": "tab:red", "path": "tab:green"}
    for phase, colour in colours.items():
        part = [r for r in rows if r["phase"] == phase]
        if not part:
            continue
        epochs = [r["epoch"] for r in part]
        ax_loss.plot(epochs, [r["train_loss"] for r in part], "-", color=colour, label=f"{phase} loss, training")
        ax_loss.plot(epochs, [r["val_loss"] for r in part], "--", color=colour, label=f"{phase} loss, validation")
        ax_err.plot(epochs, [r["val_error_px"] for r in part], "-", color=colour, label=f"trained with {phase} loss")
    ax_loss.set(xlabel="epoch", ylabel="loss", yscale="log", title=title)
    ax_err.set(xlabel="epoch", ylabel="mean trajectory error, px (validation)", yscale="log")
    for ax in (ax_loss, ax_err):
        ax.grid(True, which="both", alpha=0.3)
        if rows:
            ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)
