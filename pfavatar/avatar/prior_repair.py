"""Workaround for the NeRF's mesh prior far from the body (see the BoothAvatar report).

`AvatarField.init_from_mesh` signs grid nodes farther than 6 shell widths from the body with
the nearest of ~4000 coarse surface samples; around the hands that sign is often wrong and
the initial field has dense "mittens" there. Nodes that far from the surface are either deep
inside or clearly outside, so a filled voxelization (robust for a watertight body mesh)
decides them exactly: saturated inside density or the prior's floor. Near nodes are untouched.
Remove once the NeRF module's sign test is robust.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial import cKDTree


def repair_far_prior(field, vertices: np.ndarray, faces: np.ndarray, pitch: float = 0.01) -> int:
    """Fix the prior grid of `field` (after `init_from_mesh`) far from the mesh; returns nodes changed."""
    import trimesh

    pc = field.cfg.mesh_prior
    shape = tuple(field.log_bias.shape)
    lo, hi = field.bbox_min.double().numpy(), field.bbox_max.double().numpy()
    axes = [np.linspace(lo[d], hi[d], shape[d]) for d in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    mesh = trimesh.Trimesh(np.asarray(vertices, np.float64), np.asarray(faces, np.int64), process=False)
    surface, _ = trimesh.sample.sample_surface(mesh, 200000, seed=0)
    dist, _ = cKDTree(surface).query(pts, workers=-1)
    far = dist > 6 * pc.shell_width
    inside = mesh.voxelized(pitch=pitch).fill().is_filled(pts)
    if field.cfg.density_activation == "trunc_exp":
        dense = float(np.log(pc.sigma_inside))
    else:
        dense = float(pc.sigma_inside) if pc.sigma_inside > 20 else float(np.log(np.expm1(pc.sigma_inside)))
    bias = field.log_bias.reshape(-1).clone()
    target = torch.as_tensor(np.where(inside, dense, pc.min_log_bias), dtype=bias.dtype)
    idx = torch.as_tensor(np.nonzero(far)[0])
    changed = int((bias[idx] - target[idx]).abs().gt(1.0).sum())
    bias[idx] = target[idx]
    field.log_bias = bias.reshape(shape)
    return changed
