"""Helpers shared by test modules (import as `from support import ...`)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MICRO = ROOT / "tests" / "workflow" / "micro.yaml"  # the whole chain at the smallest settings (subject `micro`)


def run_snakemake(results: Path, targets: list[str], flags: tuple[str, ...] = (),
                  configfiles: tuple[Path, ...] = (), check: bool = True):
    """Run the real workflow with its outputs in `results` (via an extra config file)."""
    extra = results / "paths.yaml"
    extra.parent.mkdir(parents=True, exist_ok=True)
    extra.write_text(f"paths:\n  results: {results}\n")
    cmd = [sys.executable, "-m", "snakemake", "--cores", "2", "--configfile", str(ROOT / "config/config.yaml"),
           *map(str, configfiles), str(extra), *flags, "--", *targets]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}")
    return proc


def planned_jobs(output: str) -> set[str]:
    """Rule names of a dry run's "Job stats" table."""
    table = output.split("Job stats:", 1)[1] if "Job stats:" in output else ""
    return {m.group(1) for m in re.finditer(r"^(\w+)\s+\d+$", table, re.M)} - {"total"}
