"""The album photometric term: fitted photos as posed-space supervision of the canonical field.

`AlbumTerm.build` reads stage-1 artifacts (prep/<subject>/samples.json: photos, person masks,
OpenPose keypoints), fits body pose + camera per photo (`pfavatar.avatar.fit`), drops photos
whose fit is poor, and caches each usable photo's rays mapped into canonical space
(`pfavatar.avatar.photo_rays`). Each step, `loss` renders a random batch of those rays through
the canonical field and returns a masked photometric and a silhouette term.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import torch

from pfavatar.avatar.fit import FitConfig, body_keypoints_fn, fit_photos
from pfavatar.avatar.photo_rays import PhotoRays, build_photo_rays, composite_rays
from pfavatar.errors import InputError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class AlbumConfig:
    """The album's own pixels as a loss (beyond the paper; TeCH does this for one image)."""

    enabled: bool = True  # photometric + silhouette loss on fitted album photos (false = ablation)
    fit: FitConfig = field(default_factory=FitConfig)
    resolution: int = 128  # photos are used at this longer side (pixels)
    samples_per_ray: int = 48  # samples along each photo ray, over the stretch where it passes near the posed body
    max_distance: float = 0.04  # samples farther than this from the posed body's vertices are empty (m)
    dilate_px: int = 2  # outside-mask pixels this close to the fitted body's silhouette are "unknown" (occluders)
    background_keep: float = 0.5  # fraction of background rays kept (they teach emptiness around the body)
    round_trip_tolerance: float = 0.02  # drop samples whose canonical point does not skin back within this (m)
    rays_per_step: int = 1024  # photo rays rendered per training step
    silhouette_weight: float = 0.5  # weight of the silhouette term relative to the photometric term
    use_head_crops: bool = False  # also use head-crop samples (their keypoints are in crop pixels)


def _read_image(path: Path, size: tuple[int, int], gray: bool = False) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE if gray else cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(f"{path}: cannot read image")
    img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
    if gray:
        return img.astype(np.float32) / 255.0
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB).astype(np.float32) / 255.0


def _silhouette(points: np.ndarray, camera, radius: int) -> np.ndarray:
    """Binary silhouette of a dense vertex cloud: projected points, dilated and closed."""
    pix, depth = camera.project(points)
    sil = np.zeros((camera.height, camera.width), np.uint8)
    ok = (depth > 0) & (pix[:, 0] >= 0) & (pix[:, 1] >= 0) & (pix[:, 0] < camera.width) & (pix[:, 1] < camera.height)
    sil[pix[ok, 1].astype(int), pix[ok, 0].astype(int)] = 1
    k = np.ones((2 * radius + 1, 2 * radius + 1), np.uint8)
    return cv2.morphologyEx(cv2.dilate(sil, k), cv2.MORPH_CLOSE, k) > 0


@dataclass
class PhotoEntry:
    id: str
    rays: PhotoRays
    image: np.ndarray  # working-resolution RGB (for the summary)
    mask: np.ndarray


class AlbumTerm:
    """Fitted album photos and their canonical-space rays."""

    def __init__(self, entries: list[PhotoEntry], report: list[dict], cfg: AlbumConfig):
        self.entries, self.report, self.cfg = entries, report, cfg
        self.points = torch.cat([e.rays.points for e in entries]) if entries else torch.zeros(0, 1, 3)
        self.valid = torch.cat([e.rays.valid for e in entries]) if entries else torch.zeros(0, 1, dtype=torch.bool)
        self.deltas = torch.cat([e.rays.deltas for e in entries]) if entries else torch.zeros(0, 1)
        self.rgb = torch.cat([e.rays.rgb for e in entries]) if entries else torch.zeros(0, 3)
        self.label = torch.cat([e.rays.label for e in entries]) if entries else torch.zeros(0, dtype=torch.int8)

    def __len__(self) -> int:
        return len(self.rgb)

    @classmethod
    def build(cls, samples_json: Path, results_root: Path, body, cfg: AlbumConfig, seed: int) -> "AlbumTerm":
        data = json.loads(Path(samples_json).read_text())
        kinds = ("photo", "head") if cfg.use_head_crops else ("photo",)
        samples = [s for s in data["samples"] if s.get("kind", "photo") in kinds]
        kps, sizes, images, masks = [], [], [], []
        for s in samples:
            W0, H0 = int(s["width"]), int(s["height"])
            scale = cfg.resolution / max(W0, H0)
            W, H = max(8, round(W0 * scale)), max(8, round(H0 * scale))
            kp_json = json.loads((results_root / s["keypoints"]).read_text())
            kp = np.asarray(kp_json["body"], dtype=np.float64).reshape(18, 3)
            kp[:, 0] *= W / W0
            kp[:, 1] *= H / H0
            kps.append(kp)
            sizes.append((W, H))
            images.append(_read_image(results_root / s["image"], (W, H)))
            masks.append(_read_image(results_root / s["mask"], (W, H), gray=True))
        joints_fn, pose_dim, to_pose = body_keypoints_fn(body)
        fits = fit_photos(kps, sizes, joints_fn, pose_dim, cfg.fit)
        entries, report = [], []
        for i, (s, fit) in enumerate(zip(samples, fits)):
            row = {"id": s["id"], "used": False}
            if fit is None:
                row["reason"] = "too few keypoints"
                report.append(row)
                continue
            posed = body.pose(to_pose(fit.pose))
            verts = posed.vertices.numpy().astype(np.float64)
            sil = _silhouette(verts, fit.camera, radius=max(1, cfg.resolution // 128))
            m = masks[i] > 0.5
            iou = float((sil & m).sum() / max(1, (sil | m).sum()))
            row.update(fit_error=round(fit.error, 4), fit_error_px=round(fit.error_px, 2),
                       keypoints=fit.keypoints_used, silhouette_iou=round(iou, 3),
                       camera=fit.camera.to_json())
            if not fit.ok:
                row["reason"] = f"keypoint fit error {fit.error:.3f} > {cfg.fit.max_error}"
                report.append(row)
                continue
            inverse = torch.linalg.inv(posed.vertex_transforms).numpy().astype(np.float64)
            rays = build_photo_rays(images[i], masks[i], fit.camera, verts, inverse, sil,
                                    body.vertices.numpy().astype(np.float64), cfg.samples_per_ray, cfg.max_distance,
                                    cfg.dilate_px, cfg.background_keep, seed + i, cfg.round_trip_tolerance)
            row["used"], row["rays"] = True, len(rays)
            entries.append(PhotoEntry(s["id"], rays, images[i], masks[i]))
            report.append(row)
            log.info("album photo %s: fit error %.3f (%.1f px), silhouette IoU %.2f, %d rays",
                     s["id"], fit.error, fit.error_px, iou, len(rays))
        return cls(entries, report, cfg)

    def loss(self, field_fn, generator: torch.Generator) -> dict[str, torch.Tensor]:
        """Photometric (person pixels, over a random background) and silhouette terms on a ray batch."""
        n = min(self.cfg.rays_per_step, len(self))
        idx = torch.randint(0, len(self), (n,), generator=generator)
        pts, valid = self.points[idx], self.valid[idx]
        flat = pts.reshape(-1, 3)
        sigma = torch.zeros(flat.shape[0])
        rgb = torch.zeros(flat.shape[0], 3)
        vf = valid.reshape(-1)
        if vf.any():
            s, c = field_fn(flat[vf])
            sigma = sigma.index_put((vf.nonzero()[:, 0],), s.float())
            rgb = rgb.index_put((vf.nonzero()[:, 0],), c.float())
        color, alpha = composite_rays(sigma.view(n, -1), rgb.view(n, -1, 3), self.deltas[idx])
        label = self.label[idx]
        bg = torch.rand(1, 3, generator=generator)
        person = label == 1
        over = color + (1 - alpha[:, None]) * bg
        photometric = ((over - self.rgb[idx]) ** 2).sum(-1)[person].mean() if person.any() else alpha.sum() * 0
        known = label >= 0
        silhouette = ((alpha - person.float()) ** 2)[known].mean() if known.any() else alpha.sum() * 0
        return {"photo": photometric, "silhouette": silhouette}
