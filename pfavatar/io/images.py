"""Image files that pfavatar itself writes and reads back (8-bit sRGB PNG working copies)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from pfavatar.errors import InputError
from pfavatar.io.atomic import atomic_path


def to_uint8(img: np.ndarray) -> np.ndarray:
    """float [0,1] -> uint8 (uint8 passes through)."""
    if img.dtype == np.uint8:
        return img
    return (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def write_png(path: str | Path, img: np.ndarray) -> None:
    """Write RGB(A) or grayscale (float [0,1] or uint8) as PNG, atomically."""
    arr = to_uint8(np.asarray(img))
    if arr.ndim == 3 and arr.shape[2] == 3:
        arr = cv2.cvtColor(arr, cv2.COLOR_RGB2BGR)
    elif arr.ndim == 3 and arr.shape[2] == 4:
        arr = cv2.cvtColor(arr, cv2.COLOR_RGBA2BGRA)
    with atomic_path(Path(path).with_suffix(".png")) as tmp:
        if not cv2.imwrite(str(tmp), arr):
            raise InputError(f"{path}: could not write PNG")


def read_png(path: str | Path, mode: str = "rgb") -> np.ndarray:
    """Read one of our PNGs as uint8: mode 'rgb' (HxWx3), 'rgba' (HxWx4) or 'gray' (HxW)."""
    flag = cv2.IMREAD_GRAYSCALE if mode == "gray" else cv2.IMREAD_UNCHANGED
    arr = cv2.imread(str(path), flag)
    if arr is None:
        raise InputError(f"{path}: missing or unreadable image")
    if mode == "gray":
        return arr
    if arr.ndim == 2:
        arr = cv2.cvtColor(arr, cv2.COLOR_GRAY2BGR)
    if mode == "rgb":
        return cv2.cvtColor(arr[..., :3], cv2.COLOR_BGR2RGB)
    if arr.shape[2] == 3:
        arr = cv2.cvtColor(arr, cv2.COLOR_BGR2BGRA)
    return cv2.cvtColor(arr, cv2.COLOR_BGRA2RGBA)
