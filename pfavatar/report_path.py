"""`snakemake --report results/report.html ...` is typed from the repository root, but the
Snakefile's `workdir:` moves into results/, and Snakemake takes a relative report path from the
folder it runs in: this makes it relative to where snakemake was started."""

from __future__ import annotations

import dataclasses
from pathlib import Path


def report_from_start_dir(workflow, started_in: Path) -> None:
    """Wrap `workflow.create_report` so a relative report path is taken from `started_in`."""
    create_report = workflow.create_report

    def create(report_plugin, report_settings, global_report_settings):
        path = getattr(report_settings, "path", None)
        if path is not None and not Path(path).is_absolute():
            report_settings = dataclasses.replace(report_settings, path=Path(started_in) / path)
        return create_report(report_plugin, report_settings, global_report_settings)

    workflow.create_report = create
