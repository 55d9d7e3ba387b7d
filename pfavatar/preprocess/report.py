"""Per-stage lists of rejected album files, merged into the subject's report.

Each stage writes `report.json` = {"stage", "kept": [ids], "rejected": {id: reason}, ...};
`require_min_images` stops the chain with a clear message when too few photos remain.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Callable

from tqdm import tqdm

from pfavatar.errors import InputError
from pfavatar.io.atomic import write_json

log = logging.getLogger(__name__)


def stage_report(stage: str, kept: list[str], rejected: dict[str, str], **extra) -> dict:
    return {"stage": stage, "kept": sorted(kept), "rejected": dict(sorted(rejected.items())), **extra}


def write_report(folder: Path, report: dict) -> None:
    write_json(Path(folder) / "report.json", report)


def read_report(folder: Path) -> dict:
    path = Path(folder) / "report.json"
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: missing (run the earlier stage first)") from None


def require_min_images(kept: list[str], min_images: int, stage: str, rejected: dict[str, str]) -> None:
    if len(kept) < min_images:
        reasons = "; ".join(f"{k}: {v}" for k, v in sorted(rejected.items())) or "none rejected"
        raise InputError(
            f"{stage}: only {len(kept)} usable photo(s) remain, at least {min_images} needed "
            f"(ingest.min_images). Rejected so far: {reasons}"
        )


def process_each(ids: list[str], process: Callable[[str], None], stage: str,
                 rejection: type[Exception]) -> tuple[list[str], dict[str, str]]:
    """Run `process` on every image id; ids whose processing raises `rejection` are
    listed with its message instead of stopping the stage."""
    kept, rejected = [], {}
    for iid in tqdm(ids, desc=stage, disable=None):
        try:
            process(iid)
        except rejection as exc:
            rejected[iid] = str(exc)
            log.warning("%s: %s", iid, exc)
            continue
        kept.append(iid)
    return kept, rejected
