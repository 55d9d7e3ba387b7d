"""Loss log per term (JSON + CSV) and its plot, written next to the trained weights."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from pfavatar.io.atomic import atomic_path, write_json, write_text

TERMS = ("loss", "rec", "cppl")


def write_loss_log(history: list[dict], folder: Path) -> None:
    folder = Path(folder)
    write_json(folder / "loss_log.json", {"terms": list(TERMS), "steps": history})
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=["step", *TERMS, "lr"], extrasaction="ignore")
    writer.writeheader()
    writer.writerows(history)
    write_text(folder / "loss_log.csv", buf.getvalue())
    _plot(history, folder / "loss.png")


def _plot(history: list[dict], path: Path, window: int = 20) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    steps = np.array([r["step"] for r in history])
    fig, ax = plt.subplots(figsize=(7, 4), dpi=100)
    for term, label in zip(TERMS, ("total", "L_rec", "L_cppl")):
        vals = np.array([r[term] for r in history], dtype=float)
        if not np.any(vals > 0):  # e.g. L_cppl with lambda_cppl 0
            continue
        k = max(1, min(window, len(vals) // 5 or 1))
        smooth = np.convolve(vals, np.ones(k) / k, mode="valid")
        line = ax.plot(steps, vals, alpha=0.25, linewidth=0.8)[0]
        ax.plot(steps[k - 1 :], smooth, color=line.get_color(), label=f"{label} (mean of {k})")
    ax.set_xlabel("step")
    ax.set_ylabel("noise-prediction MSE")
    ax.set_yscale("log")
    ax.set_title("ControlBooth losses")
    ax.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
