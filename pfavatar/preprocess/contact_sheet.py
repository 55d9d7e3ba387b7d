"""Contact sheet: one row per sample (photo | mask | skeleton overlay | caption)."""

from __future__ import annotations

import textwrap

import cv2
import numpy as np

CELL = 192
TEXT_W = 360


def _fit(img: np.ndarray, size: int = CELL) -> np.ndarray:
    if img.ndim == 2:
        img = np.dstack([img] * 3)
    h, w = img.shape[:2]
    s = size / max(h, w)
    small = cv2.resize(img, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA)
    out = np.full((size, size, 3), 40, np.uint8)
    y, x = (size - small.shape[0]) // 2, (size - small.shape[1]) // 2
    out[y : y + small.shape[0], x : x + small.shape[1]] = small
    return out


def overlay(rgb: np.ndarray, skeleton: np.ndarray) -> np.ndarray:
    drawn = skeleton.max(axis=2) > 0
    out = (rgb * 0.5).astype(np.uint8)
    out[drawn] = skeleton[drawn]
    return out


def _text_cell(lines: list[str]) -> np.ndarray:
    cell = np.full((CELL, TEXT_W, 3), 255, np.uint8)
    y = 18
    for line in lines:
        for part in textwrap.wrap(line, 44) or [""]:
            cv2.putText(cell, part, (6, y), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (20, 20, 20), 1, cv2.LINE_AA)
            y += 16
    return cell


def contact_sheet(rows: list[dict]) -> np.ndarray:
    """rows: dicts with uint8 'image', 'mask', 'skeleton' and str 'title', 'caption'."""
    out = []
    for r in rows:
        out.append(np.hstack([
            _fit(r["image"]), _fit(r["mask"]), _fit(overlay(r["image"], r["skeleton"])),
            _text_cell([r["title"], "", r["caption"]]),
        ]))
    if not out:
        return _text_cell(["no usable samples"])
    return np.vstack(out)
