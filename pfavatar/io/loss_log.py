"""The loss log of a training stage (ControlBooth, BoothAvatar, try-on), written next to its weights:
loss_log.json ({"terms", "steps": [{"step", <term>: value, ...}]}), loss_log.csv and loss_curves.png
(one panel per term: the raw values and their moving average)."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from pfavatar.io.atomic import atomic_path, write_json, write_text

JSON, CSV, PLOT = "loss_log.json", "loss_log.csv", "loss_curves.png"
# The loss terms each training stage logs, in plot order (a row may also hold other figures: lr, t, ...).
AVATAR_TERMS = ("loss", "sds", "geo", "preserve", "photo", "surface", "silhouette", "opacity", "prior", "appearance", "camera", "sds_grad")
TERMS = {"controlbooth": ("loss", "rec", "cppl"), "boothavatar": AVATAR_TERMS, "tryon": AVATAR_TERMS}


def write_loss_log(history: list[dict], folder: Path, stage: str) -> None:
    """loss_log.json (every logged row as is), loss_log.csv (step, the stage's terms, lr) and loss_curves.png."""
    folder = Path(folder)
    terms = [k for k in TERMS[stage] if any(k in r for r in history)]
    write_json(folder / JSON, {"terms": terms, "steps": history})
    buf = io.StringIO()
    extra = ["lr"] if any("lr" in r for r in history) else []
    writer = csv.DictWriter(buf, fieldnames=["step", *terms, *extra], extrasaction="ignore")
    writer.writeheader()
    writer.writerows(history)
    write_text(folder / CSV, buf.getvalue())
    plot_loss_curves(history, terms, folder / PLOT, f"{stage} losses")


def read_loss_log(folder: Path) -> list[dict]:
    """The logged rows of a stage's loss_log.json."""
    return json.loads((Path(folder) / JSON).read_text())["steps"]


def plot_loss_curves(history: list[dict], terms: list[str], path: Path, title: str = "") -> None:
    """One panel per term with a finite non-zero value (log scale when all are positive)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import LogLocator

    series = {}
    for k in terms:
        rows = [(r["step"], r[k]) for r in history if isinstance(r.get(k), (int, float)) and math.isfinite(r[k])]
        if any(v != 0 for _, v in rows):  # e.g. not L_cppl with lambda_cppl 0
            series[k] = np.array(rows, dtype=float).T
    fig, axes = plt.subplots(1, max(1, len(series)), figsize=(3.2 * max(1, len(series)), 2.6), squeeze=False)
    for ax, (k, (steps, vals)) in zip(axes[0], series.items()):
        ax.plot(steps, vals, lw=0.5, alpha=0.4)
        if len(vals) > 10:
            w = max(2, len(vals) // 30)
            ax.plot(steps[w - 1 :], np.convolve(vals, np.ones(w) / w, mode="valid"), lw=1.2)
        ax.set_title(k)
        ax.set_xlabel("step")
        if (vals > 0).all():
            ax.set_yscale("log")
            ax.yaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))  # 8 minor ticks a decade cost half the drawing time
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)
    plt.close(fig)
