"""The avatar's radiance field in canonical body space: hash grid -> density MLP -> colour MLP.

Density = activation(raw + prior(x)), where prior is a log-density bias sampled trilinearly from a
grid precomputed from the canonical body mesh's signed distance (dense inside, a smooth sigmoid
shell, a floor far outside), so distillation starts from the body rather than a blob. Colour is
view-independent (an albedo-like radiance): with a handful of diffusion-guided views, view
dependence mostly lets the field cheat. Points outside the field's bounding box have zero density.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np
import torch
from torch import nn

from pfavatar.nerf.config import FieldConfig
from pfavatar.nerf.hashgrid import HashGrid

DEFAULT_BBOX = ((-1.0, -0.1, -0.5), (1.0, 1.9, 0.5))  # a standing ~1.7 m body in the world convention


class _TruncExp(torch.autograd.Function):
    """exp(x) with its gradient clamped at exp(15): stable like Instant-NGP's, twice differentiable."""

    @staticmethod
    def forward(ctx, x):
        ctx.save_for_backward(x)
        return torch.exp(x)

    @staticmethod
    def backward(ctx, grad):
        (x,) = ctx.saved_tensors
        return grad * torch.exp(x.clamp(max=15.0))


def trunc_exp(x: torch.Tensor) -> torch.Tensor:
    return _TruncExp.apply(x)


def grid_shape(bbox_min, bbox_max, resolution: int) -> tuple[int, int, int]:
    """Cells per axis: `resolution` along the longest side, the others in proportion (>= 2)."""
    ext = np.asarray(bbox_max, dtype=np.float64) - np.asarray(bbox_min, dtype=np.float64)
    return tuple(max(2, int(math.ceil(resolution * e / ext.max()))) for e in ext)


def sample_grid(values: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Trilinear lookup of node values (X, Y, Z) at u (N, 3) in [0, 1]^3 (clamped); differentiable in u."""
    size = torch.tensor(values.shape, device=u.device, dtype=u.dtype)
    pos = u.clamp(0.0, 1.0) * (size - 1)
    lo = torch.floor(pos).clamp(max=size - 2)
    frac = pos - lo
    lo = lo.long()
    flat = values.reshape(-1)
    sy, sz = values.shape[1] * values.shape[2], values.shape[2]
    out = 0.0
    for corner in range(8):
        bits = [(corner >> d) & 1 for d in range(3)]
        idx = (lo[:, 0] + bits[0]) * sy + (lo[:, 1] + bits[1]) * sz + (lo[:, 2] + bits[2])
        w = 1.0
        for d in range(3):
            w = w * (frac[:, d] if bits[d] else 1.0 - frac[:, d])
        out = out + w * flat[idx].to(u.dtype)
    return out


def mesh_signed_distance(vertices, faces, points: np.ndarray, spacing: float, near: float) -> np.ndarray:
    """Approximate signed distance (negative inside) from `points` (N, 3) to a triangle mesh.

    Distance to a dense surface sampling (spacing ~ `spacing`) for points within `near` of the
    surface, to a coarse sampling for the rest (their prior is saturated anyway). Near the surface
    the sign comes from the nearest sample's face normal (pseudo-normal test); far from it that
    normal is unreliable (between fingers, under the arms), so a filled voxelization with a pitch
    well below `near` decides. Needs no rtree/embree and is accurate to about the sampling
    spacing, which the smooth shell absorbs.
    """
    import trimesh
    from scipy.spatial import cKDTree

    mesh = trimesh.Trimesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64), process=False)
    out = np.full(len(points), np.inf)
    todo = np.arange(len(points))
    for count, bound in ((mesh.area / spacing**2, near), (4000, np.inf)):
        samples, face_idx = trimesh.sample.sample_surface(mesh, int(min(2_000_000, max(1000, count))), seed=0)
        dist, nearest = cKDTree(samples).query(points[todo], workers=-1, distance_upper_bound=bound)
        found = np.isfinite(dist)
        idx, nn_ = todo[found], nearest[found]
        if np.isfinite(bound):
            inside = np.einsum("ij,ij->i", points[idx] - samples[nn_], mesh.face_normals[face_idx[nn_]]) < 0
        else:
            inside = mesh.voxelized(pitch=near / 3).fill().is_filled(points[idx])
        out[idx] = np.where(inside, -dist[found], dist[found])
        todo = todo[~found]
    return out


PRIOR_BUFFERS = ("bbox_min", "bbox_max", "log_bias")  # what `AvatarField.init_from_mesh` sets: the body's mesh prior


class AvatarField(nn.Module):
    """Instant-NGP radiance field over an axis-aligned box of canonical space (metres)."""

    def __init__(self, cfg: FieldConfig | None = None, bbox=DEFAULT_BBOX, dtype: torch.dtype = torch.float32):
        super().__init__()
        self.cfg = cfg = cfg or FieldConfig()
        self.encoding = HashGrid(cfg.hash_grid, dtype=dtype)
        h, g = cfg.hidden_dim, cfg.geo_feature_dim
        self.density_net = nn.Sequential(nn.Linear(self.encoding.output_dim, h), nn.ReLU(), nn.Linear(h, 1 + g))
        self.color_net = nn.Sequential(nn.Linear(g, h), nn.ReLU(), nn.Linear(h, 3))
        self.to(dtype)
        self.register_buffer("bbox_min", torch.tensor(bbox[0], dtype=torch.float32))
        self.register_buffer("bbox_max", torch.tensor(bbox[1], dtype=torch.float32))
        self.register_buffer("log_bias", torch.zeros(2, 2, 2))  # prior grid; constant 0 until init_from_mesh
        self._host_box(bbox[0], bbox[1])

    def _host_box(self, lo, hi) -> None:
        """Keep the box on the host as well: the renderer sizes its sample arrays from it without
        reading the device."""
        self.host_bbox = (tuple(float(v) for v in lo), tuple(float(v) for v in hi))

    # ---- geometry of the box ----
    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        """World points -> hash-grid coordinates: isotropic, the longest bbox side maps to [0, 1]."""
        ext = (self.bbox_max - self.bbox_min).max()
        return (x - self.bbox_min.to(x.dtype)) / ext.to(x.dtype)

    def inside(self, x: torch.Tensor) -> torch.Tensor:
        return ((x >= self.bbox_min.to(x.dtype)) & (x <= self.bbox_max.to(x.dtype))).all(dim=-1)

    def prior(self, x: torch.Tensor) -> torch.Tensor:
        """The mesh prior's log-density bias at world points x (N, 3)."""
        u = (x - self.bbox_min.to(x.dtype)) / (self.bbox_max - self.bbox_min).to(x.dtype)
        return sample_grid(self.log_bias, u)

    # ---- queries ----
    def _compute(self, x: torch.Tensor):
        """The MLPs' autocast context: low-precision matmuls over fp32 master weights when `precision` asks."""
        if self.cfg.precision == "fp32":
            return contextlib.nullcontext()
        return torch.autocast(x.device.type, dtype=torch.bfloat16 if self.cfg.precision == "bf16" else torch.float16)

    def _hidden(self, x: torch.Tensor) -> torch.Tensor:
        with self._compute(x):
            h = self.density_net(self.encoding(self.normalize(x).clamp(0.0, 1.0)))
        return h if self.cfg.precision == "fp32" else h.float()

    def _raw(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self._hidden(x)
        raw = h[:, 0] + self.prior(x).to(h.dtype)
        if self.cfg.density_activation == "trunc_exp":
            sigma = trunc_exp(raw)
        else:
            sigma = nn.functional.softplus(raw)
        return sigma * self.inside(x).to(sigma.dtype), h[:, 1:]

    def density_residual(self, x: torch.Tensor) -> torch.Tensor:
        """The learned part of the (pre-activation) density at x (N,): 0 = exactly the mesh prior."""
        return self._hidden(x)[:, 0]

    def density(self, x: torch.Tensor) -> torch.Tensor:
        """Volume density (1/m) at world points x (N, 3) -> (N,)."""
        return self._raw(x)[0]

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """World points (N, 3) -> density (N,) and RGB in [0, 1] (N, 3)."""
        sigma, geo = self._raw(x)
        with self._compute(x):
            rgb = self.color_net(geo)
        return sigma, torch.sigmoid(rgb if self.cfg.precision == "fp32" else rgb.float())

    def normals(self, x: torch.Tensor, create_graph: bool = False) -> torch.Tensor:
        """Unit outward normals -grad(density)/|grad| at x (N, 3); differentiable if create_graph."""
        with torch.enable_grad():
            xg = x.detach().requires_grad_(True)
            sigma = self.density(xg)
            (grad,) = torch.autograd.grad(sigma.sum(), xg, create_graph=create_graph)
        return -grad / grad.norm(dim=-1, keepdim=True).clamp(min=1e-8)

    # ---- mesh prior ----
    def init_from_mesh(self, vertices, faces, fit_bbox: bool = True) -> None:
        """Make the body mesh's interior dense: set the prior grid (and, by default, the bbox).

        Target density sigma0(x) = sigma_inside * sigmoid(-(sdf(x) + surface_offset) / shell_width); the stored
        bias is activation^-1(sigma0), floored at min_log_bias, so an untrained MLP (raw ~ 0)
        renders the body.
        """
        pc = self.cfg.mesh_prior
        v = np.asarray(vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) < 4:
            raise ValueError(f"init_from_mesh: vertices must be (N>=4, 3), got {v.shape}")
        if fit_bbox:
            lo32, hi32 = (v.min(0) - pc.padding).astype(np.float32), (v.max(0) + pc.padding).astype(np.float32)
            self.bbox_min.copy_(torch.from_numpy(lo32))
            self.bbox_max.copy_(torch.from_numpy(hi32))
            self._host_box(lo32, hi32)
        lo, hi = (np.asarray(b, dtype=np.float64) for b in self.host_bbox)
        shape = grid_shape(lo, hi, pc.grid_resolution)
        axes = [np.linspace(lo[d], hi[d], shape[d]) for d in range(3)]
        pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        spacing = float((hi - lo).max() / pc.grid_resolution) / 3
        sdf = mesh_signed_distance(v, faces, pts, spacing=min(spacing, pc.shell_width / 2), near=6 * pc.shell_width + pc.surface_offset)
        sigma0 = pc.sigma_inside / (1.0 + np.exp(np.clip((sdf + pc.surface_offset) / pc.shell_width, -50, 50)))
        if self.cfg.density_activation == "trunc_exp":
            bias = np.log(np.maximum(sigma0, 1e-30))
        else:  # softplus^-1(s) = log(expm1(s))
            bias = np.where(sigma0 > 20, sigma0, np.log(np.expm1(np.maximum(sigma0, 1e-30))))
        bias = np.maximum(bias, pc.min_log_bias).reshape(shape)
        self.log_bias = torch.tensor(bias, dtype=torch.float32, device=self.bbox_min.device)

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        # the prior grid's shape depends on the mesh: adopt the checkpoint's shape before loading
        # (on the field's device: a checkpoint read on the CPU must not move the prior there)
        key = prefix + "log_bias"
        if key in state_dict:
            self.log_bias = torch.empty_like(state_dict[key], device=self.bbox_min.device)
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)
        if prefix + "bbox_min" in state_dict and prefix + "bbox_max" in state_dict:
            self._host_box(state_dict[prefix + "bbox_min"].tolist(), state_dict[prefix + "bbox_max"].tolist())


def make_optimizer(field, lr_grid: float = 1e-2, lr_mlp: float = 1e-2) -> torch.optim.Optimizer:
    """Adam with Instant-NGP's settings (betas 0.9/0.99, eps 1e-15), separate grid/MLP rates."""
    grid = list(field.encoding.parameters())
    ids = {id(p) for p in grid}
    mlp = [p for p in field.parameters() if id(p) not in ids]
    return torch.optim.Adam([{"params": grid, "lr": lr_grid}, {"params": mlp, "lr": lr_mlp}], betas=(0.9, 0.99), eps=1e-15,
                            fused=True)  # one kernel per step; skips a step on the device when told (`skip_if`)


def skip_if(optimizer: torch.optim.Optimizer, skip: torch.Tensor) -> None:
    """Make the next `optimizer.step()` a no-op where the 0-dim bool `skip` is true, decided on
    the device (the fused Adam's `found_inf`, as AMP's grad scaler uses it): no host sync."""
    optimizer.found_inf = skip.float()
