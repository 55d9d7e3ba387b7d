"""Image files that pfavatar itself writes and reads back (8-bit sRGB PNG working copies), and
the square crop every stage takes of them. Album photos in any format: `pfavatar.io.photos`."""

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


def png_bytes(img: np.ndarray) -> bytes:
    """RGB(A) or grayscale (float [0,1] or uint8) encoded as PNG (for files that embed images: GLB)."""
    arr = to_uint8(np.asarray(img))
    if arr.ndim == 3 and arr.shape[2] == 3:
        arr = cv2.cvtColor(arr, cv2.COLOR_RGB2BGR)
    elif arr.ndim == 3 and arr.shape[2] == 4:
        arr = cv2.cvtColor(arr, cv2.COLOR_RGBA2BGRA)
    ok, data = cv2.imencode(".png", arr)
    if not ok:
        raise InputError("could not encode PNG")
    return data.tobytes()


def write_png(path: str | Path, img: np.ndarray) -> None:
    """Write RGB(A) or grayscale (float [0,1] or uint8) as PNG, atomically."""
    data = png_bytes(img)
    with atomic_path(Path(path).with_suffix(".png")) as tmp:
        tmp.write_bytes(data)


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


def read_image(path: str | Path, mode: str = "rgb", size: tuple[int, int] | None = None) -> np.ndarray:
    """One of our PNGs as float32 in [0, 1]: 'rgb' (HxWx3) or 'gray' (HxW), resized to `size`
    (width, height) when given."""
    arr = read_png(path, mode)
    if size is not None and (arr.shape[1], arr.shape[0]) != tuple(size):
        arr = cv2.resize(arr, tuple(size), interpolation=cv2.INTER_AREA)
    return arr.astype(np.float32) / 255.0


def crop_square(img: np.ndarray, box: tuple[int, int, int], size: int, pad: str | float = 0.0, interp=cv2.INTER_AREA) -> np.ndarray:
    """Crop the square `box` = (x0, y0, side), padding outside the image ("replicate" or a constant
    value), and resize it to size x size (`interp` when shrinking, bilinear when enlarging)."""
    x0, y0, side = box
    h, w = img.shape[:2]
    top, left = max(0, -y0), max(0, -x0)
    bottom, right = max(0, y0 + side - h), max(0, x0 + side - w)
    if pad == "replicate":
        padded = cv2.copyMakeBorder(img, top, bottom, left, right, cv2.BORDER_REPLICATE)
    else:
        value = [float(pad)] * (img.shape[2] if img.ndim == 3 else 1)
        padded = cv2.copyMakeBorder(img, top, bottom, left, right, cv2.BORDER_CONSTANT, value=value)
    crop = padded[y0 + top : y0 + top + side, x0 + left : x0 + left + side]
    out = cv2.resize(crop, (size, size), interpolation=interp if side > size else cv2.INTER_LINEAR)
    return out.reshape(size, size, -1) if img.ndim == 3 else out
