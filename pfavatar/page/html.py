"""avatar/<subject>/index.html and results/index.html: static pages that work from file://.

Everything a page shows is beside it (images, videos and the two scripts of
`pfavatar.page.bundle`), linked by relative paths, so a copied folder keeps working.
"""

from __future__ import annotations

import json
from html import escape
from pathlib import Path

from pfavatar.io.atomic import write_text

STYLE = """
body{font-family:system-ui,sans-serif;margin:1.5em auto;max-width:1200px;padding:0 1em;color:#222}
h1{margin-bottom:.2em}h2{margin-top:1.6em;border-bottom:1px solid #ccc}
#viewer{width:100%;height:560px;display:block;border:1px solid #ccc}
.row{display:flex;gap:6px;flex-wrap:wrap;align-items:flex-start}.row figure{margin:0;text-align:center}
.row img{width:240px;border:1px solid #ddd}figcaption{font-size:.85em;color:#555}
table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:.25em .6em;text-align:right}
th:first-child,td:first-child{text-align:left}.wide img{max-width:100%}code{background:#f3f3f3;padding:0 .2em}
button{font-size:1em;margin:.4em 0}
"""
METRICS = (("psnr", "PSNR (dB)"), ("psnr_union", "PSNR in the masks' union (dB)"), ("ssim", "SSIM"), ("mask_iou", "mask IoU"))
ROWS = (("avatar", "avatar"), ("body_init", "fitted body, untextured"), ("configured_body_init", "configured body, untextured"))


def _doc(title: str, body: str, scripts: tuple[str, ...] = ()) -> str:
    tags = "".join(f'<script src="{escape(s)}"></script>' for s in scripts)
    return (f'<!doctype html><html lang="en"><head><meta charset="utf-8"><title>{escape(title)}</title>'
            f"<style>{STYLE}</style></head><body>{body}{tags}</body></html>\n")


def _fmt(value) -> str:
    return "n/a" if value is None else f"{value:.3f}" if abs(value) < 10 else f"{value:.2f}"


def _figures(evaluation: dict | None) -> str:
    if not evaluation:
        return "<p>No ground truth for this album (only synthetic albums have GT views): no evaluation.</p>"
    head = "".join(f"<th>{escape(label)}</th>" for _, label in METRICS)
    rows = "".join(f"<tr><td>{escape(label)}</td>" + "".join(f"<td>{_fmt(evaluation[key]['mean'].get(m))}</td>" for m, _ in METRICS)
                   + "</tr>" for key, label in ROWS if key in evaluation)
    return f"<table><tr><th>against the GT views</th>{head}</tr>{rows}</table>"


def _size(n: int) -> str:
    return f"{n / 1e6:.1f} MB" if n >= 1e6 else f"{n / 1e3:.0f} kB" if n >= 1e3 else f"{n} B"


def _files(folder: Path) -> str:
    """Every file of `folder` (this page included) with its size."""
    items = {p.relative_to(folder).as_posix(): _size(p.stat().st_size) for p in sorted(folder.rglob("*")) if p.is_file()}
    items.setdefault("index.html", "this page")
    return "<ul>" + "".join(f'<li><a href="{escape(name)}">{escape(name)}</a> ({size})</li>' for name, size in sorted(items.items())) + "</ul>"


def _row(items: list[tuple[str, str]]) -> str:
    return '<div class="row">' + "".join(f'<figure><img src="{escape(src)}" alt="{escape(cap)}"><figcaption>{escape(cap)}</figcaption></figure>'
                                          for src, cap in items) + "</div>"


def avatar_page(folder: Path, subject: str, *, yaws: tuple[int, ...], gt: bool, evaluation: dict | None,
                coverage: list[str], exports: dict | None, notes: list[str]) -> None:
    """Write `folder`/index.html over the files already in `folder` (list them last: they are linked)."""
    parts = [f"<h1>Avatar: {escape(subject)}</h1>", "".join(f"<p>{escape(n)}</p>" for n in notes)]
    if exports:
        t = exports["texture_vs_nerf"]
        parts += ['<h2>The avatar</h2><canvas id="viewer" data-background="#dde3ea"></canvas>',
                  '<button id="pose-toggle" type="button">show the canonical pose</button>',
                  '<p id="viewer-status"></p><p id="vrm-status">avatar.vrm: loading...</p>',
                  f"<p>The rigged avatar (<code>avatar_rigged.glb</code>: {exports['faces']} faces, "
                  f"{exports['texture_size']} px baked texture, the body's skeleton, the walk cycle). The baked texture against "
                  f"the NeRF's own 4 views: PSNR {t['psnr']:.2f} dB ({t['psnr_union']:.2f} dB inside the silhouettes). "
                  "Take-away files: <code>avatar_rigged.glb</code> (glTF 2.0: three.js, Blender, Unity), "
                  "<code>avatar.vrm</code> (VRM 1.0), <code>avatar.obj</code> + <code>.mtl</code> + "
                  "<code>avatar_texture.png</code>. The fitted body's parameters (shape, per-photo pose and camera) are in "
                  f'<a href="../../bodyfit/{escape(subject)}/fit.json">bodyfit/{escape(subject)}/fit.json</a>.</p>']
    parts.append("<h2>GT-protocol views</h2>" + _row([(f"views/rgb_{y:03d}.png", f"avatar, yaw {y}") for y in yaws]))
    if gt:
        parts.append(_row([(f"views/gt_{y:03d}.png", f"ground truth, yaw {y}") for y in yaws]))
    if (folder / "turntable.mp4").is_file():
        parts.append('<h2>Turntable</h2><video src="turntable.mp4" controls loop muted autoplay playsinline width="400"></video>')
    if (folder / "contact_sheet.png").is_file():
        parts.append('<h2>The album</h2><div class="wide"><img src="contact_sheet.png" alt="album contact sheet"></div>')
    parts.append("<h2>Coverage: what the photos saw and what was invented</h2><ul>"
                 + "".join(f"<li>{escape(line)}</li>" for line in coverage) + "</ul>")
    parts.append("<h2>Evaluation</h2>" + _figures(evaluation))
    for name, caption in (("summary.png", "Summary page"), ("loss_curves.png", "Loss curves")):
        if (folder / name).is_file():
            parts.append(f'<h2>{caption}</h2><div class="wide"><img src="{name}" alt="{caption}"></div>')
    parts.append('<p><a href="../../index.html">all subjects</a></p>')
    parts.append("<h2>Files</h2>" + _files(folder))
    scripts = ("models.js", "viewer.js") if exports else ()
    write_text(folder / "index.html", _doc(f"pfavatar: {subject}", "".join(parts), scripts))


def site_index(results: Path, report_command: str) -> None:
    """results/index.html: every subject with an avatar page, a thumbnail and its figures, and the report."""
    rows = []
    for page in sorted(Path(results).glob("avatar/*/index.html")):
        folder, subject = page.parent, page.parent.name
        evaluation = _read(folder / "evaluation.json")
        exports = _read(folder / "exports.json")
        mean = (evaluation or {}).get("avatar", {}).get("mean", {})
        texture = (exports or {}).get("texture_vs_nerf", {}).get("psnr")
        cells = "".join(f"<td>{_fmt(mean.get(m))}</td>" for m, _ in METRICS) + f"<td>{_fmt(texture)}</td>"
        rows.append(f'<tr><td><a href="avatar/{escape(subject)}/index.html"><img src="avatar/{escape(subject)}/views/rgb_000.png" '
                    f'width="96" alt="{escape(subject)}"><br>{escape(subject)}</a></td>{cells}</tr>')
    head = "".join(f"<th>{escape(label)}</th>" for _, label in METRICS) + "<th>baked texture vs NeRF PSNR (dB)</th>"
    report = ('<p><a href="report.html">The Snakemake report</a> (written by '
              f"<code>{escape(report_command)}</code> from the repository root).</p>")
    body = (f"<h1>pfavatar results</h1>{report}<table><tr><th>subject</th>{head}</tr>{''.join(rows)}</table>"
            if rows else f"<h1>pfavatar results</h1>{report}<p>No avatar built yet.</p>")
    write_text(Path(results) / "index.html", _doc("pfavatar results", body))


def _read(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None
