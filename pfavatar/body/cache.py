"""Where built body-model data is cached, shared by the workflow, tests and benchmarks.

`PFAVATAR_CACHE` if set, else `<repository>/results/cache` (results/ is the workflow's
workdir and git-ignored). Anny's first build (~1 minute, ~800 MB of intermediate files)
lands in `<cache>/anny`; later builds load it in well under a second.
"""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def cache_dir(sub: str = "") -> Path:
    root = Path(os.environ.get("PFAVATAR_CACHE") or REPO_ROOT / "results" / "cache")
    path = root / sub if sub else root
    path.mkdir(parents=True, exist_ok=True)
    return path
