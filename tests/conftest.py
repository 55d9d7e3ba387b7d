"""Shared fixtures: real photographs (scikit-image) and small albums built at test time."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("HF_HUB_OFFLINE", "1")


@pytest.fixture(scope="session")
def astronaut() -> np.ndarray:
    import skimage.data

    return skimage.data.astronaut()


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
