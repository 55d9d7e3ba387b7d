"""Head crops: the paper's "head part data", extra training samples of the face region.

A square crop around the face keypoints (nose, eyes, ears), sized from the face's own
extent (and shoulder width as a fallback), shifted to stay inside the photo and padded with
black where it cannot; resized to the training resolution with its own pose map.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import cv2
import numpy as np
from annotated_types import Ge, Gt, Interval

from pfavatar.config import NonNegativeInt

FACE = (0, 14, 15, 16, 17)  # nose, eyes, ears


@dataclass(frozen=True)
class CropsConfig:
    enabled: bool = True  # head crops as extra samples (off = the paper's "without head data" ablation)
    size: Annotated[int, Ge(32)] = 512  # output side in pixels (the training resolution)
    scale: Annotated[float, Gt(1)] = 3.2  # crop side / face extent (ear-to-ear or eye span)
    min_face_px: NonNegativeInt = 24  # faces smaller than this in the photo give no crop (too blurry)
    min_face_keypoints: Annotated[int, Interval(ge=0, le=4)] = 3  # a visible face needs the nose and at least this many face points


def face_extent(body: np.ndarray) -> float:
    ok = body[:, 2] > 0
    pts = body[list(FACE)][ok[list(FACE)], :2]
    span = float(np.ptp(pts, axis=0).max()) if len(pts) >= 2 else 0.0
    if ok[2] and ok[5]:  # shoulders: a face is about 0.4 shoulder widths across
        span = max(span, 0.4 * float(np.hypot(*(body[2, :2] - body[5, :2]))))
    return span


def head_box(body: np.ndarray, width: int, height: int, cfg: CropsConfig) -> tuple[int, int, int] | None:
    """(x0, y0, side) of the head crop in photo pixels, or None without a usable face."""
    ok = body[:, 2] > 0
    if not ok[0] or int(ok[list(FACE)].sum()) < cfg.min_face_keypoints:
        return None
    extent = face_extent(body)
    if extent < cfg.min_face_px:
        return None
    pts = body[list(FACE)][ok[list(FACE)], :2]
    cx, cy = pts.mean(axis=0)
    side = int(round(min(cfg.scale * extent, max(width, height))))
    x0 = int(round(np.clip(cx - side / 2, 0, max(0, width - side))))
    y0 = int(round(np.clip(cy - side / 2 - 0.1 * side, 0, max(0, height - side))))
    return x0, y0, side


def crop_square(img: np.ndarray, x0: int, y0: int, side: int, size: int, interp=cv2.INTER_AREA) -> np.ndarray:
    """Crop [y0:y0+side, x0:x0+side] (black outside the image) and resize to size x size."""
    h, w = img.shape[:2]
    out = np.zeros((side, side) + img.shape[2:], dtype=img.dtype)
    sx0, sy0 = max(x0, 0), max(y0, 0)
    sx1, sy1 = min(x0 + side, w), min(y0 + side, h)
    out[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = img[sy0:sy1, sx0:sx1]
    interp = interp if side > size else cv2.INTER_LINEAR
    return cv2.resize(out, (size, size), interpolation=interp)


def crop_keypoints(kp: np.ndarray | None, x0: int, y0: int, side: int, size: int) -> np.ndarray | None:
    """Keypoints mapped into the crop; those falling outside it are dropped."""
    if kp is None:
        return None
    out = kp.copy()
    s = size / side
    out[:, 0] = (kp[:, 0] - x0) * s
    out[:, 1] = (kp[:, 1] - y0) * s
    inside = (out[:, 0] >= 0) & (out[:, 0] < size) & (out[:, 1] >= 0) & (out[:, 1] < size) & (kp[:, 2] > 0)
    out[~inside] = 0.0
    return out
