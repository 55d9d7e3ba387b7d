"""The paper's Tables 1-4 (and a timing table) over a set of subjects, from the variants' records.

Each variant of each subject has `variants/<variant>/<subject>.json` (rule `variant`): the path of
every stage's output it used. The tables read the two evaluations (`evaluate/samples/...` for
stage 1, `evaluate/avatar/...` for stage 2) and the rules' benchmark files. Our rows are means
over the set's subjects; a figure any subject lacks (an unavailable metric, a missing file) is
"n/a", never a guess. The paper's published figures follow as reference rows: they are on
PuzzleIOI with real Stable Diffusion weights, ours on the set named in the caption. The best of
our rows per column is marked (bold; "best_in" in the CSV).
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from pfavatar.evaluate.bench_table import stage_seconds
from pfavatar.stages import VARIANT_STAGES

NA = "n/a"
IDENTITY = tuple((m, p) for m in ("clip_i", "dino", "clip_t") for p in ("body", "head"))
LABELS = {"clip_i": "CLIP-I", "dino": "DINO", "clip_t": "CLIP-T"}


@dataclass(frozen=True)
class Column:
    key: str
    label: str
    higher_better: bool = True
    fmt: str = "{:.4f}"


@dataclass
class Table:
    name: str
    title: str
    caption: str
    columns: tuple[Column, ...]
    rows: list[tuple[str, dict[str, float | None]]] = field(default_factory=list)  # ours
    reference: list[tuple[str, dict[str, float | None]]] = field(default_factory=list)  # the paper's
    shared: dict[str, set[str]] = field(default_factory=dict)  # row -> columns taken from the default run


IDENTITY_COLUMNS = tuple(Column(f"{m}_{p}", f"{LABELS[m]} {p}") for m, p in IDENTITY)
IMAGE_COLUMNS = (
    Column("psnr", "PSNR", fmt="{:.3f}"), Column("ssim", "SSIM", fmt="{:.3f}"), Column("lpips", "LPIPS", False, "{:.3f}"),
)
EXTRA_IMAGE_COLUMNS = (
    Column("psnr_full", "PSNR full", fmt="{:.3f}"), Column("ssim_full", "SSIM full", fmt="{:.3f}"),
    Column("lpips_full", "LPIPS full", False, "{:.3f}"), Column("psnr_union", "PSNR union", fmt="{:.3f}"),
    Column("ssim_union", "SSIM union", fmt="{:.3f}"), Column("lpips_union", "LPIPS union", False, "{:.3f}"),
    Column("mask_iou", "mask IoU", fmt="{:.3f}"),
)


def _ref(values: tuple[float, ...], columns=IDENTITY_COLUMNS) -> dict[str, float]:
    return {c.key: v for c, v in zip(columns, values)}


# The paper's published figures (PuzzleIOI, real weights), rows in the paper's order.
PAPER = {
    "table1": [("PFAvatar (paper)", _ref((0.9016, 0.9432, 0.7282, 0.9352, 0.3036, 0.2996))),
               ("PuzzleAvatar (paper)", _ref((0.8147, 0.7705, 0.6257, 0.6096, 0.2340, 0.1849))),
               ("InstantID (paper)", _ref((0.7687, 0.8164, 0.5977, 0.8302, 0.2164, 0.2711))),
               ("FreeCustom (paper)", _ref((0.8573, 0.9337, 0.7022, 0.9222, 0.2583, 0.2811))),
               ("DisenBooth (paper)", _ref((0.8445, 0.7897, 0.6930, 0.8299, 0.2783, 0.2581)))],
    "table2": [("PFAvatar (paper)", _ref((0.9125, 0.9042, 0.8072, 0.8617, 0.3546, 0.3124))),
               ("PuzzleAvatar (paper)", _ref((0.8722, 0.8652, 0.722, 0.8017, 0.2836, 0.2823))),
               ("AvatarBooth (paper)", _ref((0.8533, 0.8837, 0.6778, 0.7869, 0.2907, 0.2581)))],
    "table3": [("PFAvatar (paper)", _ref((27.576, 0.952, 0.041), IMAGE_COLUMNS)),
               ("PuzzleAvatar (paper)", _ref((24.687, 0.930, 0.062), IMAGE_COLUMNS)),
               ("TeCH (paper)", _ref((23.635, 0.919, 0.065), IMAGE_COLUMNS)),
               ("AvatarBooth (paper)", _ref((16.431, 0.758, 0.153), IMAGE_COLUMNS))],
    "table4": [("Full (paper)", _ref((0.9125, 0.9042, 0.8072, 0.8617, 0.3546, 0.3124))),
               ("w/o Head Part Data (paper)", _ref((0.8702, 0.8503, 0.7154, 0.8032, 0.2912, 0.2538))),
               ("w/o ControlBooth (paper)", _ref((0.8352, 0.8234, 0.7091, 0.8023, 0.2314, 0.2313))),
               ("w/o 3D-SDS (paper)", _ref((0.8021, 0.8127, 0.7281, 0.7819, 0.2281, 0.2134))),
               ("w/o L_geo (paper)", _ref((0.8929, 0.8831, 0.8011, 0.8590, 0.3257, 0.3081))),
               ("w/o Multi-sampling (paper)", _ref((0.8654, 0.8612, 0.7486, 0.8574, 0.2812, 0.2434)))],
}
# Table 4's rows: variant -> label, in the paper's order (no_album is this project's own).
ABLATIONS = (("full", "Full"), ("no_head_data", "w/o Head Part Data"), ("dreambooth", "w/o ControlBooth (DreamBooth)"),
             ("vanilla_sds", "w/o 3D-SDS (vanilla SDS)"), ("no_geo", "w/o L_geo"),
             ("single_resolution", "w/o Multi-sampling (one resolution)"), ("no_album", "w/o album term (ours only)"))
TIMED = VARIANT_STAGES  # the stages a variant runs again, in workflow order


def _load(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _get(obj, *keys) -> float | None:
    for k in keys:
        if not isinstance(obj, dict) or k not in obj:
            return None
        obj = obj[k]
    if isinstance(obj, bool) or not isinstance(obj, (int, float)) or math.isnan(obj):
        return None
    return float(obj)


def identity_figures(scores: dict | None) -> dict[str, float | None]:
    return {f"{m}_{p}": _get(scores, m, p) for m, p in IDENTITY}


def image_figures(image: dict | None) -> dict[str, float | None]:
    out = {k: _get(image, "puzzle", k) for k in ("psnr", "ssim", "lpips")}
    out.update({f"{k}_full": _get(image, "mean", k) for k in ("psnr", "ssim", "lpips")})
    out.update({k: _get(image, "mean", k) for k in ("psnr_union", "ssim_union", "lpips_union", "mask_iou")})
    return out


def mean_figures(per_subject: list[dict[str, float | None]]) -> dict[str, float | None]:
    """Column means; None where any subject lacks the figure (or it is not finite)."""
    keys = {k for row in per_subject for k in row}
    out = {}
    for k in keys:
        values = [row.get(k) for row in per_subject]
        ok = per_subject and all(v is not None and math.isfinite(v) for v in values)
        out[k] = sum(values) / len(values) if ok else None
    return out


@dataclass(frozen=True)
class SetResults:
    """What the workflow wrote for a set: results root, subjects, variants."""

    results: Path
    subjects: tuple[str, ...]
    variants: tuple[str, ...]
    tracks: tuple[str, ...] = ()  # variants that are tracks (what the body fit is given), all among `variants`

    def record(self, variant: str, subject: str) -> dict:
        return _load(self.results / "variants" / variant / f"{subject}.json") or {"routes": {}}

    def evaluation(self, variant: str, subject: str, stage: str) -> dict | None:
        path = self.record(variant, subject)["routes"].get(stage)
        return _load(self.results / path / "evaluation.json") if path else None

    def mean(self, variant: str, extract) -> dict[str, float | None]:
        if variant not in self.variants:
            return {}
        return mean_figures([extract(self, variant, s) for s in self.subjects])

    def seconds(self, variant: str, subject: str, stage: str) -> tuple[float | None, bool]:
        """(wall time of the stage's run, whether it was shared with the default run)."""
        path = self.record(variant, subject)["routes"].get(stage, "")
        shared = not path.startswith("variants/")
        rule = stage if shared else f"variants/{variant}/{stage}"
        return stage_seconds(self.results / "benchmarks" / rule / f"{subject}.tsv"), shared


def _stage1(which: str):
    return lambda r, v, s: identity_figures((r.evaluation(v, s, "evaluate_samples") or {}).get(which))


def _avatar_identity(r, v, s):
    return identity_figures((r.evaluation(v, s, "evaluate_avatar") or {}).get("identity"))


def _avatar_image(r, v, s):
    return image_figures((r.evaluation(v, s, "evaluate_avatar") or {}).get("image"))


def _body_init_image(r, v, s):
    """The body-only baseline: the avatar rule's score of the untrained field."""
    path = r.record(v, s)["routes"].get("avatar")
    return image_figures((_load(r.results / path / "evaluation.json") or {}).get("body_init") if path else None)


def _ablation(r, v, s):
    return {**_avatar_identity(r, v, s), **_avatar_image(r, v, s)}


def build_tables(res: SetResults, set_name: str, backend: str, unavailable: dict[str, str],
                 runs: tuple[int, int]) -> list[Table]:
    """Tables 1-4 and the timing table; `backend` names the diffusion model (captions say when
    it is the tiny random one), `unavailable` the learned metrics that read n/a and why, `runs`
    the stage runs with and without sharing (`pfavatar.variants.plan`)."""
    where = f"Ours: mean over the {len(res.subjects)} subject(s) of set `{set_name}` ({', '.join(res.subjects)})"
    if backend == "tiny":
        where += ", with the tiny random diffusion model (test-sized, untrained: figures exercise the pipeline, not the method)"
    else:
        where += f", diffusion model {backend}"
    where += ". Reference rows: the paper's published figures (PuzzleIOI, real weights), not comparable one to one."
    if unavailable:
        where += " n/a: " + "; ".join(f"{k}: {v}" for k, v in sorted(unavailable.items())) + "."
    t1 = Table("table1", "Table 1: subject identity of ControlBooth samples in novel poses (stage 1)",
               "CLIP-I / DINO: mean pairwise cosine of samples and album photos; CLIP-T: sample vs its prompt. " + where,
               IDENTITY_COLUMNS,
               [("PFAvatar (ours: ControlBooth)", res.mean("full", _stage1("personalized"))),
                ("DreamBooth (ours: vanilla ablation)", res.mean("dreambooth", _stage1("personalized"))),
                ("Base model (ours: not personalized)", res.mean("full", _stage1("base")))], PAPER["table1"])
    t2 = Table("table2", "Table 2: subject identity of the rendered avatar (stage 2)",
               "The 4 GT-protocol renders against the album photos. " + where, IDENTITY_COLUMNS,
               [("PFAvatar (ours)", res.mean("full", _avatar_identity))], PAPER["table2"])
    t3 = Table("table3", "Table 3: renders against the ground-truth views",
               "PSNR / SSIM / LPIPS (VGG) in PuzzleAvatar's protocol (4 views side by side, masked by the GT alpha); "
               "then per-view means over the full image and over the union of both masks. " + where,
               IMAGE_COLUMNS + EXTRA_IMAGE_COLUMNS,
               [("PFAvatar (ours)", res.mean("full", _avatar_image)),
                ("Body-only initialisation (ours)", res.mean("full", _body_init_image))], PAPER["table3"])
    t4 = Table("table4", "Table 4: ablations",
               "Identity of the renders against the album (the paper's columns), then PSNR / SSIM / LPIPS against the "
               "GT views in PuzzleAvatar's protocol (this project's addition). " + where,
               IDENTITY_COLUMNS + IMAGE_COLUMNS,
               [(label, res.mean(v, _ablation)) for v, label in ABLATIONS if v in res.variants], PAPER["table4"])
    t5 = Table("table5", "Table 5: tracks, by what the body fit is given",
               "The avatar and its untextured fitted body against the GT views (image columns as in Table 3), per track: "
               "blind = nothing given, height = the stature typed by its owner, gt_body = the true body shape (the "
               "protocol of the paper's and PuzzleAvatar's figures, which are known-body figures), oracle = true "
               "shape, poses and cameras. " + where, IMAGE_COLUMNS + EXTRA_IMAGE_COLUMNS,
               [row for t in res.tracks for row in ((f"{t}: avatar", res.mean(t, _avatar_image)),
                                                     (f"{t}: untextured body", res.mean(t, _body_init_image)))],
               PAPER["table3"])
    return [t1, t2, t3, t4, t5, timing_table(res, runs, where)]


def timing_table(res: SetResults, runs: tuple[int, int], where: str) -> Table:
    """Wall time per stage and variant; a stage a variant shares with the default run is marked so."""
    timing = Table("timing", "Wall time per stage and variant (s)",
                   f"Mean over the subjects of the rules' benchmark files. (default run) = the default run's output, computed "
                   f"once and shared by every variant that leaves the stage and its upstream stages alone; 'added' sums the "
                   f"stages a variant ran itself. Runs of these stages for {len(res.variants)} variant(s): {runs[0]} with sharing, "
                   f"{runs[1]} without (preprocessing is shared by every variant). {where.split('. Reference')[0]}.",
                   tuple(Column(s, s, False, "{:.1f}") for s in TIMED) + (Column("added", "added", False, "{:.1f}"),))
    for v in res.variants:
        values: dict[str, float | None] = {}
        added: float | None = 0.0
        timing.shared[v] = set()
        for stage in TIMED:
            times = [res.seconds(v, s, stage) for s in res.subjects]
            secs = [t for t, _ in times]
            values[stage] = sum(secs) / len(secs) if all(t is not None for t in secs) else None
            if all(sh for _, sh in times):
                timing.shared[v].add(stage)
            elif added is not None:
                added = None if values[stage] is None else added + values[stage]
        values["added"] = added
        timing.rows.append((v, values))
    return timing


def _best(table: Table) -> dict[str, set[str]]:
    """column key -> our rows with the best figure (none where fewer than two rows have it, or all tie)."""
    out: dict[str, set[str]] = {}
    if table.name == "timing":
        return out
    for c in table.columns:
        vals = [(v[c.key], label) for label, v in table.rows if v.get(c.key) is not None]
        top = (max if c.higher_better else min)(x for x, _ in vals) if len(vals) >= 2 else None
        winners = {label for x, label in vals if x == top}
        if top is not None and len(winners) < len(vals):
            out[c.key] = winners
    return out


def _cell(table: Table, label: str, values: dict, c: Column) -> str:
    v = values.get(c.key)
    text = "—" if c.key not in values else (NA if v is None else c.fmt.format(v))
    return text + " (default run)" if c.key in table.shared.get(label, ()) else text


def to_markdown(table: Table) -> str:
    best = _best(table)
    head = ["row"] + [c.label + (" ↑" if c.higher_better else " ↓") * (table.name != "timing") for c in table.columns]
    lines = [f"## {table.title}", "", table.caption, "", "| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for label, values in table.rows:
        cells = [_cell(table, label, values, c) for c in table.columns]
        cells = [f"**{x}**" if label in best.get(c.key, ()) else x for x, c in zip(cells, table.columns)]
        lines.append("| " + " | ".join([label] + cells) + " |")
    for label, values in table.reference:
        lines.append("| " + " | ".join([f"*{label}*"] + [_cell(table, label, values, c) for c in table.columns]) + " |")
    return "\n".join(lines) + "\n"


def to_csv(table: Table) -> str:
    best = _best(table)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["row", "source", *[c.key for c in table.columns], "best_in"])
    for source, rows in (("ours", table.rows), ("paper", table.reference)):
        for label, values in rows:
            cells = [NA if values.get(c.key) is None else repr(values[c.key]) for c in table.columns]
            w.writerow([label, source, *cells, " ".join(k for k, v in best.items() if label in v and source == "ours")])
    return buf.getvalue()


def _tex(text: str) -> str:
    return (text.replace("\\", "\\textbackslash{}").replace("_", "\\_").replace("&", "\\&").replace("%", "\\%")
            .replace("#", "\\#").replace("L\\_geo", "$\\mathcal{L}_{\\text{geo}}$").replace("↑", "$\\uparrow$")
            .replace("↓", "$\\downarrow$").replace("—", "--").replace("`", ""))


def to_latex(table: Table) -> str:
    """A booktabs table; our best per column in bold, reference rows in italics after a rule."""
    best = _best(table)
    head = ["Method"] + [c.label + ((" ↑" if c.higher_better else " ↓") if table.name != "timing" else "") for c in table.columns]
    lines = ["\\begin{table}[ht]", "\\centering", "\\small", f"\\begin{{tabular}}{{l{'c' * len(table.columns)}}}", "\\toprule",
             " & ".join(_tex(h) for h in head) + " \\\\", "\\midrule"]
    for label, values in table.rows:
        cells = [_tex(_cell(table, label, values, c)) for c in table.columns]
        cells = [f"\\textbf{{{x}}}" if label in best.get(c.key, ()) else x for x, c in zip(cells, table.columns)]
        lines.append(" & ".join([_tex(label)] + cells) + " \\\\")
    if table.reference:
        lines.append("\\midrule")
        for label, values in table.reference:
            lines.append(" & ".join([f"\\textit{{{_tex(label)}}}"] + [_tex(_cell(table, label, values, c)) for c in table.columns]) + " \\\\")
    lines += ["\\bottomrule", "\\end{tabular}", f"\\caption{{\\textbf{{{_tex(table.title)}}} {_tex(table.caption)}}}",
              f"\\label{{tab:{table.name}}}", "\\end{table}"]
    return "\n".join(lines) + "\n"
