"""The album's own pixels as supervision: photo rays mapped into canonical space.

For a photo whose body pose and camera have been fitted, each pixel's ray is sampled inside
the posed body's bounding box; every sample point takes the skinning transform of its
nearest posed vertex and is carried back to the canonical A-pose by inverse LBS. Rays are
sampled finely only where they pass near the posed body (a coarse first pass finds that
interval). The canonical field is then queried at those points and composited along the posed ray, so a
photo in any pose supervises the one canonical avatar. Points farther than `max_distance`
from the posed body are empty. The mapping depends only on the fit, so it is computed once
per photo and cached as tensors.

Pixels are labelled: person (mask), background (outside the mask and outside the dilated
silhouette of the fitted body) and unknown (outside the mask but where the body should be:
an occluder or fit error) which carries no silhouette loss, so occluders in front of the
person never carve holes in the avatar.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch
from scipy.spatial import cKDTree

from pfavatar.body.camera import Camera


@dataclass
class PhotoRays:
    """Cached canonical sample points for the usable pixels of one photo."""

    points: torch.Tensor  # (R, S, 3) canonical positions of the ray samples
    valid: torch.Tensor  # (R, S) bool: sample is near the posed body
    deltas: torch.Tensor  # (R, S) posed-space distance between samples (m)
    rgb: torch.Tensor  # (R, 3) target colour
    label: torch.Tensor  # (R,) 1 person, 0 background, -1 unknown

    def __len__(self) -> int:
        return self.points.shape[0]


def _ray_box(origins: np.ndarray, dirs: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Slab test: (near, far, hit) for rays against an axis-aligned box."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.where(np.abs(dirs) < 1e-12, 1e-12, dirs)
        t0, t1 = (lo - origins) * inv, (hi - origins) * inv
    near = np.minimum(t0, t1).max(axis=1)
    far = np.maximum(t0, t1).min(axis=1)
    near = np.maximum(near, 0.0)
    return near, far, far > near


def build_photo_rays(
    image: np.ndarray,
    mask: np.ndarray,
    camera: Camera,
    posed_vertices: np.ndarray,
    vertex_inverse: np.ndarray,
    body_silhouette: np.ndarray,
    canonical_vertices: np.ndarray | None,
    samples_per_ray: int,
    max_distance: float,
    dilate_px: int,
    background_keep: float,
    seed: int,
    round_trip_tolerance: float = 0.02,
) -> PhotoRays:
    """Rays of one photo (already at the working resolution) mapped into canonical space.

    image HxWx3 in [0,1]; mask HxW person mask in [0,1]; camera at the same resolution;
    posed_vertices (V,3) world; vertex_inverse (V,4,4) posed->canonical transform per vertex
    (inverse of the vertex's blended LBS transform); body_silhouette HxW bool of the fitted
    posed body. `background_keep` is the fraction of background rays kept (they only teach
    emptiness, and most are far from the body).
    """
    H, W = mask.shape
    pad = max_distance
    lo, hi = posed_vertices.min(0) - pad, posed_vertices.max(0) + pad
    origins, dirs = (t.reshape(-1, 3).numpy().astype(np.float64) for t in camera.rays())
    near, far, hit = _ray_box(origins, dirs, lo, hi)

    person = mask.reshape(-1) > 0.5
    kernel = np.ones((2 * dilate_px + 1, 2 * dilate_px + 1), np.uint8)
    near_body = cv2.dilate(body_silhouette.astype(np.uint8), kernel).reshape(-1) > 0
    label = np.where(person, 1, np.where(near_body, -1, 0))
    rng = np.random.default_rng(seed)
    keep = hit & ((label == 1) | ((label == 0) & (rng.random(label.shape) < background_keep)))
    idx = np.nonzero(keep)[0]

    tree = cKDTree(posed_vertices)
    # Pass 1: find where each ray runs within max_distance of the posed body (coarse samples).
    P = 96
    frac = (np.arange(P) + 0.5) / P
    t = near[idx, None] + (far[idx] - near[idx])[:, None] * frac[None]
    d, _ = tree.query((origins[idx, None] + dirs[idx, None] * t[..., None]).reshape(-1, 3), workers=-1)
    close = d.reshape(len(idx), P) <= max_distance + (far[idx] - near[idx])[:, None] / P
    hit_body = close.any(1)
    first = np.where(hit_body, np.argmax(close, 1), 0)
    last = np.where(hit_body, P - 1 - np.argmax(close[:, ::-1], 1), 0)
    step = (far[idx] - near[idx]) / P
    lo_t = np.where(hit_body, t[np.arange(len(idx)), first] - step, near[idx])
    hi_t = np.where(hit_body, t[np.arange(len(idx)), last] + step, near[idx] + 1e-3)
    # Pass 2: samples_per_ray samples in that interval only (fine steps where the body is).
    S = samples_per_ray
    frac = (np.arange(S) + 0.5) / S
    t = lo_t[:, None] + (hi_t - lo_t)[:, None] * frac[None]
    pts = origins[idx, None] + dirs[idx, None] * t[..., None]  # (R, S, 3) posed
    flat = pts.reshape(-1, 3)
    dist, nn = tree.query(flat, workers=-1)
    inv = vertex_inverse[nn]  # (N, 4, 4)
    canon = np.einsum("nij,nj->ni", inv[:, :3, :3], flat) + inv[:, :3, 3]
    valid = dist <= max_distance
    if canonical_vertices is not None:
        # Round trip: skin the canonical point forward with ITS nearest canonical vertex; where
        # body parts touch in the pose (hand on hip, arm on torso) the posed-space nearest vertex
        # belongs to the wrong part and the point does not come back: drop it.
        _, cn = cKDTree(canonical_vertices).query(canon, workers=-1)
        fwd = np.linalg.inv(vertex_inverse[cn])
        back = np.einsum("nij,nj->ni", fwd[:, :3, :3], canon) + fwd[:, :3, 3]
        valid &= np.linalg.norm(back - flat, axis=1) <= round_trip_tolerance
    deltas = np.broadcast_to(((hi_t - lo_t) / S)[:, None], t.shape)
    rgb = image.reshape(-1, 3)[idx]
    return PhotoRays(
        points=torch.as_tensor(canon.reshape(len(idx), S, 3), dtype=torch.float32),
        valid=torch.as_tensor(valid.reshape(len(idx), S)),
        deltas=torch.as_tensor(np.ascontiguousarray(deltas), dtype=torch.float32),
        rgb=torch.as_tensor(rgb, dtype=torch.float32),
        label=torch.as_tensor(label[idx], dtype=torch.int8),
    )


def composite_rays(sigma: torch.Tensor, rgb: torch.Tensor, deltas: torch.Tensor):
    """Standard emission-absorption compositing along (R, S) samples: (rgb (R,3) premultiplied, alpha (R,))."""
    a = 1.0 - torch.exp(-sigma * deltas)
    trans = torch.cumprod(torch.cat([torch.ones_like(a[:, :1]), 1.0 - a[:, :-1] + 1e-10], dim=1), dim=1)
    w = a * trans
    return (w[..., None] * rgb).sum(1), w.sum(1)
