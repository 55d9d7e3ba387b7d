"""What `avatar/<subject>` holds: GT-protocol views, turntable, GLB (plain and rigged), evaluation, one-page summary.

The 4 views use the ground-truth cameras of a synthetic album when it has them (so the
evaluation compares like with like), else the same protocol (yaw 0/90/180/270, whole body in
frame, 40 degree FOV) around the canonical body.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import cv2
import numpy as np
from annotated_types import Ge

from pfavatar.body.camera import Camera

GT_YAWS = (0, 90, 180, 270)


@dataclass(frozen=True)
class RenderOutputsConfig:
    """The finished avatar's files (turntable frames/size and mesh settings: the `nerf.export` section)."""

    view_size: Annotated[int, Ge(16)] = 512  # side of the 4 GT-protocol views (PuzzleIOI: 512)
    turntable: bool = True  # write turntable.mp4
    mesh: bool = True  # write avatar.glb (marching cubes with vertex colours)
    rigged: bool = True  # also write avatar_rigged.glb: that mesh skinned to the body's skeleton, with the walk cycle as its animation
    evaluate: bool = True  # evaluation.json against the album's GT views (synthetic albums)
    evaluate_body_init: bool = True  # also score the body-only initialisation (the untrained field), for comparison
    metrics: tuple[str, ...] = ()  # extra learned metrics (lpips, clip_i, dino: need local weights, see pfavatar.evaluate)

    def __post_init__(self):
        if self.rigged and not self.mesh:
            raise ValueError("rigged: true needs mesh: true (the rigged GLB skins that mesh)")


def read_rgb(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB).astype(np.float32) / 255.0


def read_mask(path: Path) -> np.ndarray:
    return cv2.imread(str(path), cv2.IMREAD_GRAYSCALE).astype(np.float32) / 255.0


def write_rgb(path: Path, rgb: np.ndarray) -> None:
    cv2.imwrite(str(path), cv2.cvtColor((np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8), cv2.COLOR_RGB2BGR))


def write_mask(path: Path, mask: np.ndarray) -> None:
    cv2.imwrite(str(path), (np.clip(mask, 0, 1) * 255 + 0.5).astype(np.uint8))


def gt_views_folder(album: Path) -> Path | None:
    """<album>/../gt/views of a synthetic album, when it exists."""
    folder = Path(album).parent / "gt" / "views"
    return folder if (folder / "cameras.json").is_file() else None


def protocol_cameras(body, size: int, gt_folder: Path | None) -> list[Camera]:
    if gt_folder is not None:
        cams = json.loads((gt_folder / "cameras.json").read_text())["cameras"]
        return [Camera.from_json(cams[f"{y:03d}"]).resized(size, size) for y in GT_YAWS]
    top = float(body.vertices[:, 1].max())
    radius = 1.15 * top / (2 * np.tan(np.radians(40.0) / 2))
    return [Camera.orbit(y, 0.0, radius, 40.0, size, size, target=(0.0, 0.5 * top, 0.0)) for y in GT_YAWS]


def load_gt(gt_folder: Path, size: int) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for y in GT_YAWS:
        rgb = read_rgb(gt_folder / f"rgb_{y:03d}.png")
        mask = read_mask(gt_folder / f"mask_{y:03d}.png")
        if rgb.shape[0] != size:
            rgb = cv2.resize(rgb, (size, size), interpolation=cv2.INTER_AREA)
            mask = cv2.resize(mask, (size, size), interpolation=cv2.INTER_AREA)
        out.append((rgb, mask))
    return out


def _fit(img: np.ndarray, h: int) -> np.ndarray:
    w = max(1, round(img.shape[1] * h / img.shape[0]))
    return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)


def _row(images: list[np.ndarray], h: int, width: int) -> np.ndarray:
    row = np.ones((h, width, 3), np.float32)
    x = 0
    for img in images:
        img = _fit(img, h)
        if img.shape[1] > width:  # a single wide image (loss curves): shrink to the page width
            img = cv2.resize(img, (width, max(1, round(img.shape[0] * width / img.shape[1]))), interpolation=cv2.INTER_AREA)
        if x + img.shape[1] > width:
            break
        row[: img.shape[0], x : x + img.shape[1]] = img
        x += img.shape[1] + 4
    return row


def _label(width: int, text: str) -> np.ndarray:
    """A white strip with a caption (OpenCV draws text on 8-bit images only)."""
    out = np.full((26, width, 3), 255, np.uint8)
    cv2.putText(out, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    return out.astype(np.float32) / 255.0


def summary_page(path: Path, album: list[np.ndarray], samples: np.ndarray | None, renders: list[np.ndarray],
                 gts: list[np.ndarray] | None, curves: np.ndarray | None, lines: list[str], width: int = 1400) -> None:
    """One PNG: album photos, ControlBooth sample grid, avatar renders (and GT), loss curves, figures."""
    rows = [_label(width, "album"), _row(album, 200, width)]
    if samples is not None:
        rows += [_label(width, "ControlBooth samples (skeleton / personalized / base)"),
                 _row([samples], min(360, samples.shape[0]), width)]
    rows += [_label(width, "avatar: GT-protocol views 0/90/180/270"), _row(renders, 300, width)]
    if gts:
        rows += [_label(width, "ground truth"), _row(gts, 300, width)]
    if curves is not None:
        rows += [_label(width, "loss curves"), _row([curves], min(260, curves.shape[0]), width)]
    text = np.full((22 * len(lines) + 10, width, 3), 255, np.uint8)
    for i, line in enumerate(lines):
        cv2.putText(text, line, (8, 20 + 22 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    rows.append(text.astype(np.float32) / 255.0)
    write_rgb(path, np.concatenate(rows, axis=0))
