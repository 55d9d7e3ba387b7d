"""Perspective pinhole camera in the world convention of `pfavatar.body.world`.

OpenCV camera space (+x right, +y down, +z forward); `w2c` maps world to camera; pixel
centres at integer + 0.5. Torch tensors (float32) so the NeRF renderer can use the rays
directly; numpy in, numpy out for `project` when given numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """World-to-camera 4x4 (OpenCV axes) for a camera at `eye` looking at `target`."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, up)
    if np.linalg.norm(right) < 1e-8:  # looking straight up/down: pick any right vector
        right = np.cross(fwd, np.array([0.0, 0.0, 1.0]))
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    rot = np.stack([right, down, fwd])  # rows: camera axes in world coordinates
    w2c = np.eye(4)
    w2c[:3, :3] = rot
    w2c[:3, 3] = -rot @ eye
    return w2c


def orbit_eye(azimuth_deg: float, elevation_deg: float, radius: float, target=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Camera position on a sphere around `target`: azimuth 0 on +Z, 90 on +X."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    offset = radius * np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
    return np.asarray(target, dtype=np.float64) + offset


@dataclass
class Camera:
    """Intrinsics K (3x3), extrinsics w2c (4x4), image size in pixels."""

    K: torch.Tensor
    w2c: torch.Tensor
    width: int
    height: int

    @classmethod
    def from_fov(cls, fov_y_deg: float, width: int, height: int, w2c, cx=None, cy=None) -> "Camera":
        f = 0.5 * height / math.tan(math.radians(fov_y_deg) / 2)
        K = torch.tensor(
            [[f, 0.0, width / 2 if cx is None else cx], [0.0, f, height / 2 if cy is None else cy], [0.0, 0.0, 1.0]],
            dtype=torch.float32,
        )
        return cls(K=K, w2c=torch.as_tensor(np.asarray(w2c), dtype=torch.float32), width=width, height=height)

    @classmethod
    def orbit(cls, azimuth_deg, elevation_deg, radius, fov_y_deg, width, height, target=(0.0, 0.0, 0.0)) -> "Camera":
        eye = orbit_eye(azimuth_deg, elevation_deg, radius, target)
        return cls.from_fov(fov_y_deg, width, height, look_at(eye, target))

    @property
    def c2w(self) -> torch.Tensor:
        return torch.linalg.inv(self.w2c)

    @property
    def center(self) -> torch.Tensor:
        return self.c2w[:3, 3]

    @property
    def fov_y_deg(self) -> float:
        return math.degrees(2 * math.atan(0.5 * self.height / float(self.K[1, 1])))

    def resized(self, width: int, height: int) -> "Camera":
        """The same view at another resolution (intrinsics scaled)."""
        K = self.K.clone()
        K[0] *= width / self.width
        K[1] *= height / self.height
        return Camera(K=K, w2c=self.w2c.clone(), width=width, height=height)

    def to_camera(self, points):
        """World points (N, 3) -> camera-space points (N, 3)."""
        pts = torch.as_tensor(points, dtype=torch.float32)
        return pts @ self.w2c[:3, :3].T + self.w2c[:3, 3]

    def project(self, points):
        """World points (N, 3) -> (pixels (N, 2), depth (N,)). Numpy in -> numpy out."""
        is_np = isinstance(points, np.ndarray)
        cam = self.to_camera(points)
        depth = cam[:, 2]
        uv = cam @ self.K.T
        pix = uv[:, :2] / uv[:, 2:3].clamp(min=1e-8)
        if is_np:
            return pix.numpy().astype(np.float64), depth.numpy().astype(np.float64)
        return pix, depth

    def rays(self, device=None) -> tuple[torch.Tensor, torch.Tensor]:
        """Ray origins and unit directions in world space, each (H, W, 3), through pixel centres."""
        ys, xs = torch.meshgrid(
            torch.arange(self.height, dtype=torch.float32) + 0.5,
            torch.arange(self.width, dtype=torch.float32) + 0.5,
            indexing="ij",
        )
        dirs_cam = torch.stack(
            [(xs - self.K[0, 2]) / self.K[0, 0], (ys - self.K[1, 2]) / self.K[1, 1], torch.ones_like(xs)], dim=-1
        )
        c2w = self.c2w
        dirs = dirs_cam @ c2w[:3, :3].T
        dirs = dirs / dirs.norm(dim=-1, keepdim=True)
        origins = c2w[:3, 3].expand_as(dirs)
        if device is not None:
            origins, dirs = origins.to(device), dirs.to(device)
        return origins.contiguous(), dirs.contiguous()

    def to_json(self) -> dict:
        return {"K": self.K.tolist(), "w2c": self.w2c.tolist(), "width": self.width, "height": self.height}

    @classmethod
    def from_json(cls, d: dict) -> "Camera":
        return cls(
            K=torch.tensor(d["K"], dtype=torch.float32),
            w2c=torch.tensor(d["w2c"], dtype=torch.float32),
            width=int(d["width"]),
            height=int(d["height"]),
        )
