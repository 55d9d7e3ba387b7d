"""Ingest: album files -> normalized sRGB 8-bit PNG working copies (+ given alpha masks).

The album folder is only read. Unusable files are listed with their reason in the report
and skipped; the stage stops only when fewer than `min_images` usable photos remain.
"""

from __future__ import annotations

import hashlib
import logging
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

from annotated_types import Ge

from pfavatar.config import Count
from pfavatar.errors import InputError
from pfavatar.io.album import UnusableImage, list_album, read_album_image
from pfavatar.io.images import write_png
from pfavatar.preprocess.report import require_min_images, stage_report

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class IngestConfig:
    max_side: Annotated[int, Ge(64)] = 1024  # longer side of working copies; larger photos are downscaled
    min_side: Count = 128  # photos whose shorter side is below this are rejected as too small
    min_images: Count = 3  # the chain stops with a clear message below this many usable photos


ID_MAX = 64


def image_id(path: Path, taken: set[str]) -> str:
    """A safe, unique id from the file name (used for every artifact of the photo)."""
    base = re.sub(r"[^A-Za-z0-9_-]+", "_", path.stem).strip("_") or "image"
    if len(base) > ID_MAX:  # artifact names add suffixes; file systems stop at 255 bytes
        base = f"{base[:ID_MAX - 9]}_{hashlib.sha256(path.name.encode('utf-8', 'surrogateescape')).hexdigest()[:8]}"
    candidate, n = base, 1
    while candidate in taken:
        n += 1
        candidate = f"{base}_{n}"
    taken.add(candidate)
    return candidate


def ingest_album(album: Path, out: Path, cfg: IngestConfig) -> dict:
    """Write working copies of every usable photo under `out`; return the report."""
    album = Path(album)
    if not album.is_dir():
        raise InputError(f"{album}: album folder not found (put the photos in data/<subject>/images/ "
                         "or set subjects.<subject>.album)")
    files = list_album(album)
    kept, rejected, sources, taken = [], {}, {}, set()
    for path in files:
        rel = str(path.relative_to(album))
        iid = image_id(path, taken)
        try:
            img = read_album_image(path, cfg.max_side)
        except UnusableImage as exc:
            rejected[rel] = str(exc)
            log.warning("%s: %s", rel, exc)
            continue
        w, h = img.original_size
        if min(w, h) < cfg.min_side:
            rejected[rel] = f"too small ({w}x{h} px, shorter side must be at least {cfg.min_side})"
            continue
        write_png(out / "images" / f"{iid}.png", img.rgb)
        if img.alpha is not None:
            write_png(out / "alpha" / f"{iid}.png", img.alpha)
        sources[iid] = {"file": rel, "format": img.source_format, "original_size": [w, h],
                        "size": [img.rgb.shape[1], img.rgb.shape[0]], "has_alpha": img.alpha is not None,
                        "focal_35mm": img.focal_35mm}
        kept.append(iid)
    require_min_images(kept, cfg.min_images, "ingest", rejected)
    return stage_report("ingest", kept, rejected, sources=sources, min_images=cfg.min_images,
                        album=str(album), files=len(files))
