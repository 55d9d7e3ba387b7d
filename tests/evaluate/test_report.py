"""tables/<set> and its Snakemake report on a micro set (two variants: full and no_geo), over a
results folder whose stage outputs are stand-ins (tiny images): the plan, the real `variant` and
`tables` rules, the report directive and the report() outputs of every stage with their captions,
the report written where the README's command says (a path relative to the repository root)."""

import os
import re

import numpy as np
import yaml

from pfavatar.io.images import write_png
from support import ROOT, run_snakemake

REPORTED = {"prep/demo": ["contact_sheet.png"], "controlbooth/demo": ["samples.png"],
            "avatar/demo": ["summary.png", "loss_curves.png", "turntable.mp4"],
            "variants/no_geo/avatar/demo": ["summary.png", "loss_curves.png", "turntable.mp4"]}


def test_report_of_a_micro_tables_run(tmp_path):
    results = tmp_path / "results"
    cfg = tmp_path / "micro.yaml"
    cfg.write_text(yaml.safe_dump({"bench": {"sets": {"micro": ["demo"]}, "variants": ["full", "no_geo"], "tracks": []}}))
    summary = run_snakemake(results, ["tables/micro"], flags=("--summary",), configfiles=(cfg,)).stdout
    outputs = re.findall(r"^(\S+)\t\S+\t(\w+)\t", summary, re.M)
    rules = [rule for _, rule in outputs]
    assert rules.count("variant") == 2 and rules.count("boothavatar_variant") == 1 and "controlbooth_variant" not in rules
    stand_ins = [(path, rule) for path, rule in outputs if rule not in ("variant", "tables")]
    assert len(stand_ins) >= 15
    for path, _ in stand_ins:
        target = results / path
        if target.suffix == ".json":
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text("{}")
        else:
            target.mkdir(parents=True, exist_ok=True)
            for name in REPORTED.get(path, []):
                if name.endswith(".png"):
                    write_png(target / name, np.full((8, 8, 3), 0.5, np.float32))
                else:
                    (target / name).write_bytes(b"\x00\x00\x00\x18ftypmp42")
    evaluations = [p for p, rule in stand_ins if rule.startswith("evaluate_")]
    run_snakemake(results, evaluations, flags=("--touch", "--rerun-triggers", "mtime"), configfiles=(cfg,))  # workflow order
    run_snakemake(results, ["tables/micro"], configfiles=(cfg,), flags=("--rerun-triggers", "mtime"))
    assert "n/a" in (results / "tables/micro/table4.md").read_text()
    # the README's form: a path relative to the repository root, where the command is typed
    html = results / "report.html"
    proc = run_snakemake(results, ["tables/micro"], configfiles=(cfg,), flags=("--report", os.path.relpath(html, ROOT)))
    assert html.stat().st_size > 10_000
    assert 'href="report.html"' in (results / "index.html").read_text()
    added = set(re.findall(r"Adding (\S+) \(", proc.stdout + proc.stderr))
    assert {"contact_sheet.png", "samples.png", "summary.png", "loss_curves.png", "turntable.mp4", "table4.md",
            "timing.md"} <= added, added
