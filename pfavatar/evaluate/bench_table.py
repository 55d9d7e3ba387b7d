"""Benchmark tables over a set of subjects: avatar quality, body-fit accuracy and wall time per stage.

One row per subject from what the workflow already wrote under results/: the avatar's and
the body-only baseline's scores (avatar/<s>/evaluation.json: on the GT views, and `holdout_*`
on the album photos BoothAvatar never trained on, inside their person masks; `refined_*`: the fit
after BoothAvatar refined its cameras and poses), the album fit's accuracy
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
          "boothavatar", "avatar")
# column -> (file under results/ with {avatar} / {bodyfit} = the stage's output folder, JSON path, Markdown format)
FIGURES: dict[str, tuple[str, tuple[str, ...], str]] = {
    "psnr": ("{avatar}/evaluation.json", ("avatar", "mean", "psnr"), "{:.2f}"),
    "psnr_union": ("{avatar}/evaluation.json", ("avatar", "mean", "psnr_union"), "{:.2f}"),
    "psnr_puzzle": ("{avatar}/evaluation.json", ("avatar", "puzzle", "psnr"), "{:.2f}"),
    "ssim": ("{avatar}/evaluation.json", ("avatar", "mean", "ssim"), "{:.3f}"),
    "lpips": ("{avatar}/evaluation.json", ("avatar", "mean", "lpips"), "{:.3f}"),
    "mask_iou": ("{avatar}/evaluation.json", ("avatar", "mean", "mask_iou"), "{:.3f}"),
    "body_psnr": ("{avatar}/evaluation.json", ("body_init", "mean", "psnr"), "{:.2f}"),
    "body_psnr_union": ("{avatar}/evaluation.json", ("body_init", "mean", "psnr_union"), "{:.2f}"),
    "body_mask_iou": ("{avatar}/evaluation.json", ("body_init", "mean", "mask_iou"), "{:.3f}"),
    "holdout_psnr": ("{avatar}/evaluation.json", ("holdout", "avatar", "mean", "psnr"), "{:.2f}"),
    "holdout_ssim": ("{avatar}/evaluation.json", ("holdout", "avatar", "mean", "ssim"), "{:.3f}"),
    "holdout_lpips": ("{avatar}/evaluation.json", ("holdout", "avatar", "mean", "lpips"), "{:.3f}"),
    "holdout_coverage": ("{avatar}/evaluation.json", ("holdout", "avatar", "mean", "coverage"), "{:.3f}"),
    "holdout_psnr_covered": ("{avatar}/evaluation.json", ("holdout", "avatar", "mean", "psnr_covered"), "{:.2f}"),
    "holdout_psnr_union": ("{avatar}/evaluation.json", ("holdout", "avatar", "mean", "psnr_union"), "{:.2f}"),
    "holdout_psnr_union_matched": ("{avatar}/evaluation.json", ("holdout", "avatar", "mean", "psnr_union_matched"), "{:.2f}"),
    "holdout_mask_iou": ("{avatar}/evaluation.json", ("holdout", "avatar", "mean", "mask_iou"), "{:.3f}"),
    "holdout_unseen": ("{avatar}/evaluation.json", ("holdout", "avatar", "mean", "unseen"), "{:.3f}"),
    "holdout_psnr_unseen": ("{avatar}/evaluation.json", ("holdout", "avatar", "mean", "psnr_unseen"), "{:.2f}"),
    "holdout_body_psnr": ("{avatar}/evaluation.json", ("holdout", "body_init", "mean", "psnr"), "{:.2f}"),
    "pa_mpjpe_mm": ("{bodyfit}/fit_accuracy.json", ("mean", "pa_mpjpe_mm"), "{:.1f}"),
    "pa_mpjpe_seen_mm": ("{bodyfit}/fit_accuracy.json", ("mean", "pa_mpjpe_seen_mm"), "{:.1f}"),
    "mpjpe_mm": ("{bodyfit}/fit_accuracy.json", ("mean", "mpjpe_mm"), "{:.1f}"),
    "rotation_error_deg": ("{bodyfit}/fit_accuracy.json", ("mean", "rotation_error_deg"), "{:.1f}"),
    "max_used_rotation_error_deg": ("{bodyfit}/fit_accuracy.json", ("mean", "max_used_rotation_error_deg"), "{:.1f}"),
    "shape_vertex_error_mm": ("{bodyfit}/fit_accuracy.json", ("mean", "shape_vertex_error_mm"), "{:.1f}"),
    "shape_vertex_error_scaled_mm": ("{bodyfit}/fit_accuracy.json", ("mean", "shape_vertex_error_scaled_mm"), "{:.1f}"),
    "height_ratio": ("{bodyfit}/fit_accuracy.json", ("mean", "height_ratio"), "{:.3f}"),
    "fit_silhouette_iou": ("{bodyfit}/fit_accuracy.json", ("mean", "silhouette_iou"), "{:.3f}"),
    "registration_cm": ("{bodyfit}/fit_accuracy.json", ("mean", "registration_cm"), "{:.2f}"),
    "refined_pa_mpjpe_mm": ("{avatar}/evaluation.json", ("fit_refined", "mean", "pa_mpjpe_mm"), "{:.1f}"),
    "refined_rotation_error_deg": ("{avatar}/evaluation.json", ("fit_refined", "mean", "rotation_error_deg"), "{:.1f}"),
}
# column -> (figure, minus figure): the avatar's gain over the untextured fitted body it starts from
GAINS = {"gain_psnr": ("psnr", "body_psnr"), "gain_psnr_union": ("psnr_union", "body_psnr_union")}
TIME_COLUMNS = tuple(f"time_{stage}_s" for stage in STAGES) + ("time_total_s",)
COLUMNS = ("track", "subject", *FIGURES, *GAINS, *TIME_COLUMNS)
LABELS = ("track", "subject")
# The stages a track routes (pfavatar.variants), and the default output folder of each.
ROUTED = {"controlbooth": "controlbooth/{s}", "bodyfit": "bodyfit/{s}", "boothavatar": "boothavatar/{s}", "avatar": "avatar/{s}"}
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


def benchmark_file(stage: str, subject: str, route: str) -> str:
    """Snakemake's benchmark file of a stage's output folder (a variant's copy has its own)."""
    parts = route.split("/")
    prefix = f"variants/{parts[1]}/" if parts[0] == "variants" else ""
    return f"benchmarks/{prefix}{stage}/{subject}.tsv"


def subject_row(results: Path, subject: str, synth_name: str | None, routes: dict[str, str] | None = None,
                track: str = "") -> Row:
    """The table row of one subject; `synth_name` names its synthetic album (None: a real album,
    so no synth stage is expected); `routes` the output folder of each routed stage under the
    row's track (default: the default outputs)."""
    routes = {stage: path.format(s=subject) for stage, path in ROUTED.items()} | (routes or {})
    row: Row = {"track": track, "subject": subject}
    for column, (pattern, keys, _) in FIGURES.items():
        row[column] = _figure(results / pattern.format(**routes), keys)
    for column, (a, b) in GAINS.items():
        row[column] = None if row[a] is None or row[b] is None else row[a] - row[b]
    total: float | None = 0.0
    for stage, column in zip(STAGES, TIME_COLUMNS):
        if stage == "synth" and synth_name is None:
            row[column] = None
            continue
        name = synth_name if stage == "synth" else subject
        file = benchmark_file(stage, name, routes[stage]) if stage in routes else f"benchmarks/{stage}/{name}.tsv"
        row[column] = stage_seconds(results / file)
        total = None if total is None or row[column] is None else total + row[column]
    row["time_total_s"] = total
    return row


def mean_row(rows: list[Row], track: str = "") -> Row:
    """Column means; n/a (None) for a column any subject lacks (a mean over a subset would not
    be the set's)."""
    out: Row = {"track": track, "subject": "mean"}
    for column in COLUMNS[len(LABELS):]:
        values = [r[column] for r in rows]
        out[column] = None if not values or any(v is None for v in values) else sum(values) / len(values)
    return out


def bench_rows(results: Path, subjects: dict[str, str | None],
               tracks: dict[str, dict[str, dict[str, str]]] | None = None) -> list[Row]:
    """{subject: synthetic album name or None} and {track: {subject: {stage: output folder}}}
    -> per track, a row per subject, then the track's mean row (one unnamed track by default)."""
    rows: list[Row] = []
    for track, routes in (tracks or {"": {}}).items():
        group = [subject_row(results, s, name, routes.get(s), track) for s, name in subjects.items()]
        rows += group + [mean_row(group, track)]
    return rows


def to_csv(rows: list[Row]) -> str:
    """Full-precision CSV, "n/a" for missing figures."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({c: NA if r[c] is None else (r[c] if c in LABELS else repr(float(r[c]))) for c in COLUMNS})
    return buf.getvalue()


def to_markdown(rows: list[Row], title: str) -> str:
    """A readable table per track: scores, gains over the untextured body, then wall times (seconds)."""
    formats = {**{c: f for c, (_, _, f) in FIGURES.items()}, **{c: "{:+.2f}" for c in GAINS},
               **{c: "{:.1f}" for c in TIME_COLUMNS}}
    columns = COLUMNS[1:]

    def cell(r: Row, c: str) -> str:
        v = r[c]
        return NA if v is None else (str(v) if c in LABELS else formats[c].format(v))

    lines = [f"# {title}", "",
             "Scores against the synthetic ground truth (avatar: 4 canonical GT views, full image, union of masks "
             "and PuzzleAvatar's protocol; body fit: album photos); gain = avatar minus its untextured fitted body; "
             "holdout_*: held-out album photos inside their person masks (no ground truth needed; coverage: the share "
             "of the mask the render reaches, psnr_covered: the PSNR there; psnr_union: the render over the photo itself, "
             "scored over the union of the mask and the render's cover, so a render spilling past the person pays; "
             "psnr_union_matched: the same once the photo's own colour transform and key light are fitted to it; "
             "mask_iou: that cover against the mask; unseen: the share showing surface no trained "
             "photo saw, psnr_unseen: the PSNR there); registration_cm: how far from the surface it shows the fit puts "
             "a photo's colour (median per photo, on the true body); "
             "wall time per stage in seconds. n/a = not available."]
    for track in dict.fromkeys(r["track"] for r in rows):
        if track:
            lines += ["", f"## {TRACK_TITLES.get(track, track)}"]
        lines += ["", "| " + " | ".join(columns) + " |", "|" + " --- |" * len(columns)]
        lines += ["| " + " | ".join(cell(r, c) for c in columns) + " |" for r in rows if r["track"] == track]
    return "\n".join(lines) + "\n"


# What each of the shipped tracks gives the fit (a track is a variant, see config `bench.tracks`).
TRACK_TITLES = {
    "blind": "blind: nothing given (an anonymous album)",
    "height": "height: the stature given, as its owner would type it",
    "gt_body": "gt_body: the true body shape given; poses and cameras fitted (the paper's and PuzzleAvatar's protocol)",
    "oracle": "oracle: true shape, poses and cameras",
}
