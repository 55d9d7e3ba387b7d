"""What `avatar/<subject>` holds: GT-protocol views, turntable, GLB (plain; rigged and textured), VRM, OBJ, evaluation, one-page summary.

The 4 views use the ground-truth cameras of a synthetic album when it has them (so the
evaluation compares like with like), else the same protocol (yaw 0/90/180/270, whole body in
frame, 40 degree FOV) around the canonical body.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import cv2
import numpy as np
import torch
from annotated_types import Ge, Interval

from pfavatar.avatar.trainer import render_cameras
from pfavatar.body.camera import Camera
from pfavatar.config import NonNegativeInt
from pfavatar.evaluate.metrics import evaluate_views
from pfavatar.io.atomic import write_json
from pfavatar.nerf.export import cell_size, extract_mesh, write_glb, write_turntable
from pfavatar.io.images import read_image, write_png

GT_YAWS = (0, 90, 180, 270)
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RenderOutputsConfig:
    """The finished avatar's files (turntable frames/size and mesh settings: the `nerf.export` section)."""

    view_size: Annotated[int, Ge(16)] = 512  # side of the 4 GT-protocol views (PuzzleIOI: 512)
    turntable: bool = True  # write turntable.mp4
    mesh: bool = True  # write avatar.glb (marching cubes with vertex colours)
    rigged: bool = True  # also write the take-away exports of that mesh with a baked texture: avatar_rigged.glb (skinned to the body's skeleton, the walk cycle as its animation), avatar.vrm (VRM 1.0), avatar.obj + .mtl + avatar_texture.png
    texture_size: Annotated[int, Interval(ge=64, le=8192)] = 1024  # side of the baked texture atlas (px)
    texture_faces: Annotated[int, Ge(0)] = 20000  # the exported mesh is decimated to about this many faces before UV unwrapping (0: keep all)
    page: bool = True  # write index.html: the offline page (viewer of the rigged avatar, views, figures, files; needs `make setup`'s npm packages)
    evaluate: bool = True  # evaluation.json: against the album's GT views (synthetic albums) and on the photos BoothAvatar held out (any album)
    evaluate_body_init: bool = True  # also score the body-only initialisation (the untrained field) on both, for comparison
    holdout_size: NonNegativeInt = 256  # longer side (px) at which the held-out photos are rendered and scored (0 = the album term's resolution; posed rendering is slow)

    def __post_init__(self):
        if self.rigged and not self.mesh:
            raise ValueError("rigged: true needs mesh: true (the rigged GLB skins that mesh)")


def write_avatar_files(folder: Path, field, occupancy, cams: list[Camera], cfg: RenderOutputsConfig, nerf_cfg, body,
                       name: str) -> list[dict]:
    """views/rgb_*.png, mask_*.png and cameras.json (yaws 0/90/180/270), turntable.mp4,
    avatar.glb and the take-away exports (skinned to `body`, walking; `exports.json` says how
    close the baked texture is to the NeRF) as configured; returns the rendered views
    (`render_cameras`' dicts)."""
    with torch.no_grad():
        views = render_cameras(field, occupancy, cams, nerf_cfg)
    (folder / "views").mkdir(exist_ok=True)
    for yaw, v in zip(GT_YAWS, views):
        write_png(folder / "views" / f"rgb_{yaw:03d}.png", v["composite"])
        write_png(folder / "views" / f"mask_{yaw:03d}.png", v["alpha"])
    write_json(folder / "views" / "cameras.json", {f"{y:03d}": c.to_json() for y, c in zip(GT_YAWS, cams)})
    if cfg.turntable:
        write_turntable(folder / "turntable.mp4", field, occupancy, nerf_cfg.export, nerf_cfg.render)
    if cfg.mesh:
        ex = nerf_cfg.export
        v, f, c = extract_mesh(field, ex.mesh_resolution, ex.mesh_density_level)
        write_glb(folder / "avatar.glb", v, f, c)
        if cfg.rigged:
            from pfavatar.avatar.exports import texture_fidelity, write_exports
            from pfavatar.body.walk import anny_walk
            from pfavatar.nerf.bake import bake

            mesh = bake(field, v, f, size=cfg.texture_size, max_faces=cfg.texture_faces,
                        inset=0.5 * cell_size(field, ex.mesh_resolution))
            walk = anny_walk(body, ex.turntable_fps)
            files = write_exports(folder, mesh, body, walk.poses, walk.fps, name)
            fidelity = texture_fidelity(mesh, cams, views)
            write_json(folder / "exports.json", {"files": files, "faces": len(mesh.faces), "vertices": len(mesh.vertices),
                                                 "texture_size": cfg.texture_size, "texture_vs_nerf": fidelity})
            log.info("exports: %d faces, texture vs NeRF PSNR %.2f dB (%.2f dB in the silhouettes)",
                     len(mesh.faces), fidelity["psnr"], fidelity["psnr_union"])
    return views


def score_views(views: list[dict], gts: list[tuple[np.ndarray, np.ndarray]]) -> dict:
    """`evaluate_views` of `render_cameras` dicts against GT views: their premultiplied colour
    with their alpha, so a half-covered edge pixel scores as the composite a viewer sees."""
    return evaluate_views([(v["premultiplied"], v["alpha"]) for v in views], gts)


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
        rgb = read_image(gt_folder / f"rgb_{y:03d}.png")
        mask = read_image(gt_folder / f"mask_{y:03d}.png", "gray")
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
    sections = [("album", album, 200)]
    if samples is not None:
        sections.append(("ControlBooth samples (skeleton / personalized / base)", [samples], min(360, samples.shape[0])))
    sections.append(("avatar: GT-protocol views 0/90/180/270", renders, 300))
    if gts:
        sections.append(("ground truth", gts, 300))
    if curves is not None:
        sections.append(("loss curves", [curves], min(260, curves.shape[0])))
    page(path, sections, lines, width)


def page(path: Path, sections: list[tuple[str, list[np.ndarray], int]], lines: list[str], width: int = 1400) -> None:
    """One PNG of captioned image rows (caption, images, row height in px) and lines of text."""
    rows = []
    for caption, images, height in sections:
        rows += [_label(width, caption), _row(images, height, width)]
    text = np.full((22 * len(lines) + 10, width, 3), 255, np.uint8)
    for i, line in enumerate(lines):
        cv2.putText(text, line, (8, 20 + 22 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    rows.append(text.astype(np.float32) / 255.0)
    write_png(path, np.concatenate(rows, axis=0))
