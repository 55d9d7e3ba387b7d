"""Benchmark tables over a set of subjects: avatar quality, body-fit accuracy and wall time per stage.

One row per subject from what the workflow already wrote under results/: the avatar's and
the body-only baseline's scores (avatar/<s>/evaluation.json: on the GT views, and `holdout_*`
on the album photos BoothAvatar never trained on, inside their person masks; `refined_*`: the fit
after BoothAvatar refined its cameras), the album fit's accuracy
against the synthetic ground truth (bodyfit/<s>/fit_accuracy.json) and Snakemake's
benchmark files (benchmarks/<rule>/<s>.tsv, column `s`). A figure that is missing is None
("n/a" in the tables), never a guess: a stage time with no benchmark file, a total with a
stage missing, and a mean with any subject missing are all n/a.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

# Per-subject rules timed, in workflow order (`synth` is timed under the album's name).
STAGES = ("synth", "ingest", "segment", "pose", "crops", "captions", "prep", "controlbooth", "bodyfit",
          "boothavatar", "render")
# column -> (file under results/ with {s} = subject, JSON path to the figure, Markdown format)
FIGURES: dict[str, tuple[str, tuple[str, ...], str]] = {
    "psnr": ("avatar/{s}/evaluation.json", ("avatar", "mean", "psnr"), "{:.2f}"),
    "psnr_union": ("avatar/{s}/evaluation.json", ("avatar", "mean", "psnr_union"), "{:.2f}"),
    "ssim": ("avatar/{s}/evaluation.json", ("avatar", "mean", "ssim"), "{:.3f}"),
    "mask_iou": ("avatar/{s}/evaluation.json", ("avatar", "mean", "mask_iou"), "{:.3f}"),
    "body_psnr": ("avatar/{s}/evaluation.json", ("body_init", "mean", "psnr"), "{:.2f}"),
    "body_mask_iou": ("avatar/{s}/evaluation.json", ("body_init", "mean", "mask_iou"), "{:.3f}"),
    "holdout_psnr": ("avatar/{s}/evaluation.json", ("holdout", "avatar", "mean", "psnr"), "{:.2f}"),
    "holdout_ssim": ("avatar/{s}/evaluation.json", ("holdout", "avatar", "mean", "ssim"), "{:.3f}"),
    "holdout_lpips": ("avatar/{s}/evaluation.json", ("holdout", "avatar", "mean", "lpips"), "{:.3f}"),
    "holdout_body_psnr": ("avatar/{s}/evaluation.json", ("holdout", "body_init", "mean", "psnr"), "{:.2f}"),
    "pa_mpjpe_mm": ("bodyfit/{s}/fit_accuracy.json", ("mean", "pa_mpjpe_mm"), "{:.1f}"),
    "mpjpe_mm": ("bodyfit/{s}/fit_accuracy.json", ("mean", "mpjpe_mm"), "{:.1f}"),
    "rotation_error_deg": ("bodyfit/{s}/fit_accuracy.json", ("mean", "rotation_error_deg"), "{:.1f}"),
    "shape_vertex_error_mm": ("bodyfit/{s}/fit_accuracy.json", ("mean", "shape_vertex_error_mm"), "{:.1f}"),
    "shape_vertex_error_scaled_mm": ("bodyfit/{s}/fit_accuracy.json", ("mean", "shape_vertex_error_scaled_mm"), "{:.1f}"),
    "height_ratio": ("bodyfit/{s}/fit_accuracy.json", ("mean", "height_ratio"), "{:.3f}"),
    "fit_silhouette_iou": ("bodyfit/{s}/fit_accuracy.json", ("mean", "silhouette_iou"), "{:.3f}"),
    "refined_pa_mpjpe_mm": ("avatar/{s}/evaluation.json", ("fit_refined", "mean", "pa_mpjpe_mm"), "{:.1f}"),
    "refined_rotation_error_deg": ("avatar/{s}/evaluation.json", ("fit_refined", "mean", "rotation_error_deg"), "{:.1f}"),
}
TIME_COLUMNS = tuple(f"time_{stage}_s" for stage in STAGES) + ("time_total_s",)
COLUMNS = ("subject", *FIGURES, *TIME_COLUMNS)
NA = "n/a"

Row = dict[str, str | float | None]


def _figure(path: Path, keys: tuple[str, ...]) -> float | None:
    """A number from a JSON file, or None when the file, the key or a finite value is missing."""
    try:
        value = json.loads(path.read_text())
        for k in keys:
            value = value[k]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
        return None
    return float(value)


def stage_seconds(path: Path) -> float | None:
    """Wall time of a Snakemake benchmark file (the `s` column; the mean of repeats), else None."""
    try:
        rows = list(csv.DictReader(io.StringIO(path.read_text()), delimiter="\t"))
        times = [float(r["s"]) for r in rows]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return sum(times) / len(times) if times else None


def subject_row(results: Path, subject: str, synth_name: str | None) -> Row:
    """The table row of one subject; `synth_name` names its synthetic album (None: a real album,
    so no synth stage is expected)."""
    row: Row = {"subject": subject}
    for column, (pattern, keys, _) in FIGURES.items():
        row[column] = _figure(results / pattern.format(s=subject), keys)
    total: float | None = 0.0
    for stage, column in zip(STAGES, TIME_COLUMNS):
        if stage == "synth" and synth_name is None:
            row[column] = None
            continue
        row[column] = stage_seconds(results / "benchmarks" / stage / f"{synth_name if stage == 'synth' else subject}.tsv")
        total = None if total is None or row[column] is None else total + row[column]
    row["time_total_s"] = total
    return row


def mean_row(rows: list[Row]) -> Row:
    """Column means; n/a (None) for a column any subject lacks (a mean over a subset would not
    be the set's)."""
    out: Row = {"subject": "mean"}
    for column in COLUMNS[1:]:
        values = [r[column] for r in rows]
        out[column] = None if not values or any(v is None for v in values) else sum(values) / len(values)
    return out


def bench_rows(results: Path, subjects: dict[str, str | None]) -> list[Row]:
    """{subject: synthetic album name or None} -> a row per subject, then the mean row."""
    rows = [subject_row(results, s, name) for s, name in subjects.items()]
    return rows + [mean_row(rows)]


def to_csv(rows: list[Row]) -> str:
    """Full-precision CSV, "n/a" for missing figures."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({c: NA if r[c] is None else (r[c] if c == "subject" else repr(float(r[c]))) for c in COLUMNS})
    return buf.getvalue()


def to_markdown(rows: list[Row], title: str) -> str:
    """A readable table: scores then wall times (seconds)."""
    formats = {**{c: f for c, (_, _, f) in FIGURES.items()}, **{c: "{:.1f}" for c in TIME_COLUMNS}}

    def cell(r: Row, c: str) -> str:
        v = r[c]
        return NA if v is None else (str(v) if c == "subject" else formats[c].format(v))

    lines = [f"# {title}", "",
             "Scores against the synthetic ground truth (avatar: 4 canonical GT views; body fit: album photos); "
             "holdout_*: held-out album photos inside their person masks (no ground truth needed); "
             "wall time per stage in seconds. n/a = not available.", "",
             "| " + " | ".join(COLUMNS) + " |", "|" + " --- |" * len(COLUMNS)]
    lines += ["| " + " | ".join(cell(r, c) for c in COLUMNS) + " |" for r in rows]
    return "\n".join(lines) + "\n"
