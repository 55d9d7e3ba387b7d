"""Reading a user's photo album with OpenImageIO, robustly and without touching it.

Every readable format OIIO knows (JPEG, PNG, TIFF 8/16 bit, WebP, EXR, GIF first frame, ...)
becomes an sRGB float32 HWC image in [0, 1] plus an optional alpha mask. EXIF orientation is
applied, CMYK and grayscale are converted, linear float formats (EXR, HDR) are encoded to
sRGB. Problems are raised as `UnusableImage` with a short reason for the ingest report.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

LINEAR_FORMATS = {"openexr", "hdr", "rla", "dpx"}


class UnusableImage(Exception):
    """A file of the album that cannot be used; `str(exc)` is the reason."""


@dataclass
class AlbumImage:
    rgb: np.ndarray  # H x W x 3 float32 sRGB in [0, 1]
    alpha: np.ndarray | None  # H x W float32 in [0, 1], or None
    source_format: str
    original_size: tuple[int, int]  # (width, height) after orientation, before downscaling
    focal_35mm: float | None = None  # EXIF 35 mm-equivalent focal length (mm), when the file has it


def list_album(folder: Path) -> list[Path]:
    """Files of the album in name order; hidden files and folders are skipped silently."""
    folder = Path(folder)
    files = []
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder)
        if any(part.startswith(".") for part in rel.parts):
            continue
        if path.is_file():
            files.append(path)
    return files


def _srgb_encode(linear: np.ndarray) -> np.ndarray:
    linear = np.clip(linear, 0.0, 1.0)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * np.power(linear, 1 / 2.4) - 0.055)


def _to_rgb(pixels: np.ndarray, names: tuple[str, ...], spec) -> tuple[np.ndarray, np.ndarray | None]:
    upper = [n.upper() for n in names]
    alpha = None
    if 0 <= spec.alpha_channel < pixels.shape[-1]:
        alpha = pixels[..., spec.alpha_channel]
    elif "A" in upper:
        alpha = pixels[..., upper.index("A")]
    if all(c in upper for c in "CMYK"):
        c, m, y, k = (pixels[..., upper.index(ch)] for ch in "CMYK")
        rgb = np.stack([(1 - c) * (1 - k), (1 - m) * (1 - k), (1 - y) * (1 - k)], axis=-1)
    elif all(c in upper for c in "RGB"):
        rgb = np.stack([pixels[..., upper.index(ch)] for ch in "RGB"], axis=-1)
    else:
        colour = [i for i, n in enumerate(upper) if n != "A"]
        if not colour:
            raise UnusableImage("no colour channels")
        grey = pixels[..., colour[0]]
        rgb = np.stack([grey] * 3, axis=-1)
    return rgb, alpha


def read_album_image(path: Path, max_side: int) -> AlbumImage:
    """Read one album file; raise UnusableImage(reason) if it cannot be used."""
    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise UnusableImage(f"cannot stat file ({exc.strerror})") from None
    if size == 0:
        raise UnusableImage("empty file (0 bytes)")
    hints = oiio.ImageSpec()
    hints.attribute("oiio:UnassociatedAlpha", 1)  # keep colour unpremultiplied
    inp = oiio.ImageInput.open(str(path), hints)
    if inp is None:
        msg = oiio.geterror().replace(f'"{path}"', "it").replace(str(path), "it").strip()
        raise UnusableImage(f"not a readable image ({msg.splitlines()[0] if msg else 'unknown format'})")
    try:
        spec = inp.spec()
        fmt = inp.format_name()
        pixels = inp.read_image(0, 0, 0, spec.nchannels, "float")
        err = inp.geterror()  # e.g. libjpeg's "Premature end of JPEG file" on a truncated file
    finally:
        inp.close()
    if pixels is None or err:
        detail = (err or "read failed").splitlines()[0].replace(f'("{path}")', "").strip()
        raise UnusableImage(f"truncated or corrupt image ({detail})")
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 4:  # volumetric: first slice
        pixels = pixels[0]
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    pixels = np.nan_to_num(pixels, nan=0.0, posinf=1.0, neginf=0.0)
    rgb, alpha = _to_rgb(pixels, tuple(spec.channelnames), spec)
    if fmt in LINEAR_FORMATS:
        rgb = _srgb_encode(rgb)
    rgb = np.clip(rgb, 0.0, 1.0).astype(np.float32)
    if alpha is not None:
        alpha = np.clip(alpha, 0.0, 1.0).astype(np.float32)
        if alpha.min() >= 0.999:  # an all-opaque alpha carries no mask
            alpha = None
    orientation = int(spec.get_int_attribute("Orientation", 1))
    focal = float(spec.get_float_attribute("Exif:FocalLengthIn35mmFilm", 0.0) or 0.0)
    rgb = _orient(rgb, orientation)
    alpha = None if alpha is None else _orient(alpha, orientation)
    h, w = rgb.shape[:2]
    original = (w, h)
    scale = max_side / max(h, w)
    if scale < 1.0:
        rgb, alpha = _resize(rgb, alpha, scale)
    return AlbumImage(rgb=np.ascontiguousarray(rgb), alpha=alpha, source_format=fmt, original_size=original,
                      focal_35mm=focal if focal > 0 else None)


_ORIENT = {
    2: lambda a: a[:, ::-1],
    3: lambda a: a[::-1, ::-1],
    4: lambda a: a[::-1],
    5: lambda a: np.swapaxes(a, 0, 1),
    6: lambda a: np.rot90(a, k=-1),
    7: lambda a: np.swapaxes(a, 0, 1)[::-1, ::-1],
    8: lambda a: np.rot90(a, k=1),
}


def _orient(img: np.ndarray, orientation: int) -> np.ndarray:
    """Apply an EXIF orientation (1-8) so the image is upright (same mapping as OIIO reorient)."""
    op = _ORIENT.get(orientation)
    return img if op is None else np.ascontiguousarray(op(img))


def _resize(rgb: np.ndarray, alpha: np.ndarray | None, scale: float):
    import cv2

    h, w = rgb.shape[:2]
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    rgb = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
    if alpha is not None:
        alpha = cv2.resize(alpha, size, interpolation=cv2.INTER_AREA)
    return rgb, alpha
