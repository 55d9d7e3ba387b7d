"""The album side of the identity metrics: each usable photo's person over white, with keypoints."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pfavatar.evaluate.metrics import composite
from pfavatar.io.images import read_png


def album_items(samples_json: Path, data_root: Path) -> list[dict]:
    """{"image": HWC [0,1] (person composited over white), "keypoints": (18, 3) or None} per album
    photo of prep/<subject>/samples.json (head crops are cut by the metric, not taken from crops/)."""
    meta = json.loads(Path(samples_json).read_text())
    out = []
    for s in meta["samples"]:
        if s.get("kind", "photo") != "photo":
            continue
        rgba = read_png(data_root / s["rgba"], "rgba").astype(np.float32) / 255.0
        kp = None
        if s.get("keypoints") and (data_root / s["keypoints"]).is_file():
            kp = np.asarray(json.loads((data_root / s["keypoints"]).read_text())["body"], np.float64)
        out.append({"image": composite(rgba[..., :3], rgba[..., 3]), "keypoints": kp, "id": s["id"]})
    return out
