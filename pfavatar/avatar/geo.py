"""Local geometry loss L_geo (paper eq. 4): keep hands and face on the body model's part meshes.

Points are drawn on the part meshes' surfaces (nudged a little inside, "on mesh") and at a
small distance outside them along the surface normal ("off mesh"); off-mesh points that land
close to another part of the body (between fingers, chin on chest) are dropped, so the loss
never asks for empty space inside the body. Squared hinges push density above tau_max on the
mesh and below tau_min off it. The sampled points are fixed per run (drawn once from a seed)
and a random subset is used each step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial import cKDTree

from pfavatar.config import Count, NonNegative, Positive


@dataclass(frozen=True)
class GeoConfig:
    """Local geometry loss settings."""

    enabled: bool = True  # L_geo on (false = ablation "without L_geo")
    weight: NonNegative = 1.0  # lambda_geo (paper: 1.0); the trainer's `weights.geo` schedule multiplies it
    parts: tuple[str, ...] = ("face", "left_hand", "right_hand")  # body-model part meshes to constrain
    tau_max: Positive = 20.0  # density floor on the mesh (field density units, 1/m)
    tau_min: NonNegative = 0.5  # density ceiling off the mesh
    normalize: bool = True  # divide the hinges by tau_max so lambda_geo = 1 is on the scale of the other terms
    inside_depth: NonNegative = 0.003  # on-mesh points are pushed up to this far inside the surface (m)
    outside_min: NonNegative = 0.01  # off-mesh points lie between these distances outside the surface (m)
    outside_max: Positive = 0.04
    num_points: Count = 20000  # points sampled once per run, per kind (on / off)
    batch: Count = 4096  # points evaluated per step, per kind


def _sample_surface(vertices: np.ndarray, faces: np.ndarray, n: int, rng: np.random.Generator):
    """Area-weighted random surface points and their face normals."""
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    normals = cross / np.maximum(2 * area[:, None], 1e-12)
    idx = rng.choice(len(faces), size=n, p=area / area.sum())
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tri[idx]
    pts = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    return pts, normals[idx]


class GeoSampler:
    """On- and off-mesh points around the given part meshes, in canonical space."""

    def __init__(self, parts: list[tuple[np.ndarray, np.ndarray]], body: tuple[np.ndarray, np.ndarray], cfg: GeoConfig, seed: int,
                 device: torch.device | str = "cpu"):
        rng = np.random.default_rng(seed)
        self.cfg = cfg
        verts = np.concatenate([p[0] for p in parts])
        offset, faces = 0, []
        for v, f in parts:
            faces.append(np.asarray(f) + offset)
            offset += len(v)
        pts, nrm = _sample_surface(verts.astype(np.float64), np.concatenate(faces), cfg.num_points, rng)
        on = pts - nrm * rng.uniform(0.0, cfg.inside_depth, (len(pts), 1))
        # Off-mesh candidates: outward along the normal, kept only if nothing of the body is closer.
        body_pts, _ = _sample_surface(np.asarray(body[0], np.float64), np.asarray(body[1]), 200000, rng)
        tree = cKDTree(body_pts)
        cand_pts, cand_nrm = _sample_surface(verts.astype(np.float64), np.concatenate(faces), 2 * cfg.num_points, rng)
        dist = rng.uniform(cfg.outside_min, cfg.outside_max, (len(cand_pts), 1))
        off = cand_pts + cand_nrm * dist
        nearest, _ = tree.query(off)
        keep = nearest > 0.7 * dist[:, 0]
        off = off[keep][: cfg.num_points]
        self.on = torch.as_tensor(on, dtype=torch.float32, device=device)
        self.off = torch.as_tensor(off, dtype=torch.float32, device=device)

    def batch(self, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """A random subset of each kind, on the points' device (indices drawn on the host)."""
        b = self.cfg.batch
        i = torch.randint(0, len(self.on), (min(b, len(self.on)),), generator=generator).to(self.on.device)
        j = torch.randint(0, len(self.off), (min(b, len(self.off)),), generator=generator).to(self.off.device)
        return self.on[i], self.off[j]


def geo_loss(density_on: torch.Tensor, density_off: torch.Tensor, cfg: GeoConfig) -> torch.Tensor:
    """Eq. 4: mean squared hinge, density >= tau_max on the mesh and <= tau_min off it."""
    scale = cfg.tau_max if cfg.normalize else 1.0
    on = torch.relu(cfg.tau_max - density_on) / scale
    off = torch.relu(density_off - cfg.tau_min) / scale
    return (on.square().mean() + off.square().mean())
