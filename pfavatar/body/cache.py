"""Where built body-model data is cached, shared by the workflow, tests and benchmarks.

`PFAVATAR_CACHE` if set, else `$XDG_CACHE_HOME/pfavatar` (`~/.cache/pfavatar`). The data belongs
to the installed body model, not to one results folder: Anny's first build (about 3 minutes on
2 cores, ~800 MB of intermediate files, done by `make setup`) lands in `<cache>/anny`, and every
later build, from any results folder, loads it in well under a second. `build_lock` keeps
parallel rules from building it twice at once.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path
from typing import Iterator

REPO_ROOT = Path(__file__).resolve().parents[2]


def cache_dir(sub: str = "") -> Path:
    user_cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    root = Path(os.environ.get("PFAVATAR_CACHE") or user_cache / "pfavatar")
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
