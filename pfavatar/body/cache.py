"""Where built body-model data is cached, shared by the workflow, tests and benchmarks.

`PFAVATAR_CACHE` if set, else `<repository>/results/cache` (results/ is the workflow's
workdir and git-ignored). Anny's first build (~1 minute, ~800 MB of intermediate files)
lands in `<cache>/anny`; later builds load it in well under a second. `build_lock` keeps
parallel rules of a fresh results folder from building it twice at once.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path
from typing import Iterator

REPO_ROOT = Path(__file__).resolve().parents[2]


def cache_dir(sub: str = "") -> Path:
    root = Path(os.environ.get("PFAVATAR_CACHE") or REPO_ROOT / "results" / "cache")
    path = root / sub if sub else root
    path.mkdir(parents=True, exist_ok=True)
    return path


@contextlib.contextmanager
def build_lock(sub: str) -> Iterator[None]:
    """One builder at a time for `cache_dir(sub)`: parallel stages of a fresh results folder
    wait for the first build instead of repeating it."""
    with open(cache_dir() / f"{sub}.lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
