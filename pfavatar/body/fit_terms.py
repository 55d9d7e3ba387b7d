"""The album fit's image terms: pinhole projection, the robust keypoint loss and the silhouette
chamfer, batched over photos (and facing hypotheses).

The silhouette term is a two-sided chamfer in pixels, differentiable without a rasterizer:
projected body vertices outside the mask pay their distance to it (a distance transform),
mask contour pixels pay their distance to the nearest projected vertex. Pixels beyond the
image border are unknown (truncated photos), and both sides are robust (Geman-McClure) so an
occluder costs a bounded amount. Losses are in units of the person's 2D size.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch

from pfavatar.body.camera import Camera
from pfavatar.body.fit_rig import gm
from pfavatar.body.model import Body, Pose
from pfavatar.body.raster import rasterize


def project(pts: torch.Tensor, R: torch.Tensor, t: torch.Tensor, f: torch.Tensor, wh: torch.Tensor) -> torch.Tensor:
    """World points (B, N, 3) -> pixels (B, N, 2) through cameras (B, 3, 3), (B, 3), focal (B,), size (B, 2)."""
    cam = pts @ R.transpose(1, 2) + t[:, None]
    z = cam[..., 2].clamp(min=1e-3)
    return cam[..., :2] / z[..., None] * f[:, None, None] + wh[:, None] / 2


def keypoint_loss(pix: torch.Tensor, target: torch.Tensor, conf: torch.Tensor, size2d: torch.Tensor, scale: float) -> torch.Tensor:
    """(B,) confidence-weighted robust keypoint error, in units of each photo's person size."""
    r2 = ((pix - target[..., :2]).norm(dim=-1) / size2d[:, None]).square()
    return (conf * gm(r2, scale)).sum(1) / conf.sum(1).clamp(min=1e-6)


# OpenPose-18 bones whose 3D direction the detector's world keypoints give: shoulders, arms,
# legs, the neck to the nose, and the hip line (the torso's turn).
WORLD_BONES = ((1, 2), (1, 5), (2, 3), (3, 4), (5, 6), (6, 7), (8, 9), (9, 10), (11, 12), (12, 13), (1, 0), (8, 11))


def world_direction_loss(cam_pts: torch.Tensor, world: torch.Tensor, conf: torch.Tensor, scale: float) -> torch.Tensor:
    """(B,) robust disagreement of the fitted joints' bone directions (camera frame, (B, 18, 3))
    with the detector's 3D keypoints' (B, 18, 3): the chord between unit directions, weighted by
    both ends' 2D confidence (B, 18); 0 for a row without world keypoints (all zero)."""
    a, b = (list(ix) for ix in zip(*WORLD_BONES))
    fit = torch.nn.functional.normalize(cam_pts[:, b] - cam_pts[:, a], dim=-1)
    seg = world[:, b] - world[:, a]
    w = conf[:, a] * conf[:, b] * (seg.norm(dim=-1) > 1e-6)
    r2 = (fit - torch.nn.functional.normalize(seg, dim=-1)).square().sum(-1)
    return (w * gm(r2, scale)).sum(1) / w.sum(1).clamp(min=1e-6)


def ray_frame_to_camera(direction: np.ndarray, pixel: tuple[float, float], f: float, wh: tuple[float, float]) -> np.ndarray:
    """A direction (3,) given in the frame of the ray through `pixel` (z along the ray: what a
    detector reads off an image crop there) in camera axes: the smallest rotation taking the
    optical axis to that ray applied to it."""
    ray = np.array([pixel[0] - wh[0] / 2, pixel[1] - wh[1] / 2, f], dtype=np.float64)
    ray /= np.linalg.norm(ray)
    v, c = np.cross([0.0, 0.0, 1.0], ray), ray[2]
    V = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return (np.eye(3) + V + V @ V / (1.0 + c)) @ np.asarray(direction, dtype=np.float64)


def direction_loss(fit: torch.Tensor, target: torch.Tensor, scale: float | torch.Tensor) -> torch.Tensor:
    """(B,) robust chord between unit directions (B, 3), at a scale per row or for all; 0 for a row without a target (all zero)."""
    r2 = (torch.nn.functional.normalize(fit, dim=-1) - target).square().sum(-1)
    return gm(r2, scale) * (target.abs().sum(-1) > 0)


def silhouette(body: Body, pose: Pose, camera: Camera) -> np.ndarray:
    """(H, W) bool silhouette of the posed body mesh seen by `camera`."""
    with torch.no_grad():
        return rasterize(camera, body.pose(pose).vertices, body.faces).mask.numpy()


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 0.0


def photo_camera(R: torch.Tensor, t: torch.Tensor, f: float, width: int, height: int) -> Camera:
    w2c = np.eye(4)
    w2c[:3, :3] = R.numpy()
    w2c[:3, 3] = t.numpy()
    return Camera(K=torch.tensor([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1]], dtype=torch.float32),
                  w2c=torch.as_tensor(w2c, dtype=torch.float32), width=width, height=height)


def mask_size(width: int, height: int, resolution: int) -> tuple[int, int]:
    """A photo's size with its longer side at `resolution` (where masks are compared)."""
    s = resolution / max(width, height)
    return max(8, round(width * s)), max(8, round(height * s))


class Silhouettes:
    """Per-photo silhouette targets at the mask resolution: outside-distance maps and contour points."""

    def __init__(self, masks: list[np.ndarray | None], sizes: list[tuple[int, int]], resolution: int, contour_points: int,
                 rng: np.random.Generator):
        self.maps, self.contours, self.scales, self.present = [], [], [], []
        for mask, (width, height) in zip(masks, sizes):
            self.scales.append(resolution / max(width, height))
            if mask is None:
                self.present.append(False)
                self.maps.append(torch.zeros(1, 1, 2, 2, dtype=torch.float64))
                self.contours.append(torch.zeros(0, 2, dtype=torch.float64))
                continue
            W, H = mask_size(width, height, resolution)
            m = (cv2.resize(np.asarray(mask, np.float32), (W, H), interpolation=cv2.INTER_AREA) > 0.5).astype(np.uint8)
            dist = cv2.distanceTransform(1 - m, cv2.DIST_L2, 5).astype(np.float64)
            self.maps.append(torch.from_numpy(dist)[None, None])
            cnts, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            pts = np.concatenate([c[:, 0] for c in cnts]) if cnts else np.zeros((0, 2), int)
            inner = (pts[:, 0] > 1) & (pts[:, 1] > 1) & (pts[:, 0] < W - 2) & (pts[:, 1] < H - 2)  # the frame is no contour
            pts = pts[inner]
            if len(pts) > contour_points:
                pts = pts[rng.choice(len(pts), contour_points, replace=False)]
            self.contours.append(torch.from_numpy(pts.astype(np.float64) + 0.5))
            self.present.append(bool(m.any()))

    def loss(self, b: int, pix: torch.Tensor, size2d: float, scale: float) -> torch.Tensor:
        """Chamfer of projected vertices `pix` (N, 2, photo pixels) against photo b's mask."""
        if not self.present[b]:
            return pix.sum() * 0
        s = self.scales[b]
        q = pix * s
        dmap = self.maps[b]
        H, W = dmap.shape[-2:]
        grid = torch.stack([q[:, 0] / W * 2 - 1, q[:, 1] / H * 2 - 1], -1)[None, None]
        outside = torch.nn.functional.grid_sample(dmap, grid, align_corners=False, padding_mode="zeros")[0, 0, 0]
        inside_img = (q[:, 0] >= 0) & (q[:, 1] >= 0) & (q[:, 0] < W) & (q[:, 1] < H)
        norm = size2d * s
        term = gm((outside / norm).square(), scale)[inside_img].mean() if inside_img.any() else pix.sum() * 0
        c = self.contours[b]
        if len(c):
            d2 = torch.cdist(c, q).amin(1).square() / norm**2
            term = term + gm(d2, scale).mean()
        return term
