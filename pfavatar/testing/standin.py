"""A textured analytic stand-in subject: a ~1.7 m capsule figure in A-pose, world convention.

Ground truth for the NeRF's tests and benchmark until synthetic subjects from `pfavatar.synth`
are used: an exact density field (smooth union of capsules, sharp sigmoid shell) with an outfit
(striped top with a front patch, jeans, shoes, skin, hair), its 4 GT-protocol views rendered
with the same volume renderer at a fine step, and its surface as a mesh (marching cubes of the
signed distance) for `AvatarField.init_from_mesh`.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from pfavatar.body.camera import Camera

# (start, end, radius) in metres; feet at y = 0, facing +Z, left is +X
CAPSULES = {
    "torso": ((0.0, 0.95, 0.0), (0.0, 1.38, 0.0), 0.15),
    "head": ((0.0, 1.58, 0.0), (0.0, 1.60, 0.0), 0.105),
    "leg_l": ((0.1, 0.06, 0.02), (0.09, 0.88, 0.0), 0.07),
    "leg_r": ((-0.1, 0.06, 0.02), (-0.09, 0.88, 0.0), 0.07),
    "arm_l": ((0.2, 1.40, 0.0), (0.52, 0.96, 0.0), 0.045),
    "arm_r": ((-0.2, 1.40, 0.0), (-0.52, 0.96, 0.0), 0.045),
}
SKIN, HAIR, RED, WHITE, BLUE, JEANS, SHOE = (
    (0.92, 0.72, 0.58), (0.18, 0.10, 0.05), (0.85, 0.12, 0.15), (0.95, 0.95, 0.92), (0.15, 0.35, 0.85),
    (0.20, 0.28, 0.50), (0.08, 0.08, 0.08))


class StandinField(nn.Module):
    """Analytic field: density sigma_inside * sigmoid(-sdf / shell); outfit colours by part."""

    def __init__(self, sigma_inside: float = 400.0, shell: float = 0.004, smooth: float = 0.03):
        super().__init__()
        self.sigma_inside, self.shell, self.smooth = sigma_inside, shell, smooth
        caps = list(CAPSULES.values())
        self.register_buffer("cap_a", torch.tensor([c[0] for c in caps]))
        self.register_buffer("cap_ab", torch.tensor([c[1] for c in caps]) - self.cap_a)
        self.register_buffer("cap_r", torch.tensor([c[2] for c in caps]))
        self.register_buffer("bbox_min", torch.tensor([-0.7, -0.05, -0.3]))
        self.register_buffer("bbox_max", torch.tensor([0.7, 1.8, 0.3]))

    def parts(self, x: torch.Tensor) -> torch.Tensor:
        """Signed distance to each capsule (N, parts)."""
        ax = x[:, None, :] - self.cap_a.to(x.dtype)
        ab = self.cap_ab.to(x.dtype)
        h = ((ax * ab).sum(-1) / (ab * ab).sum(-1)).clamp(0, 1)
        return (ax - h[..., None] * ab).norm(dim=-1) - self.cap_r.to(x.dtype)

    def sdf(self, x: torch.Tensor) -> torch.Tensor:
        """Smooth union (log-sum-exp with scale `smooth`) of the capsules."""
        return -self.smooth * torch.logsumexp(-self.parts(x) / self.smooth, dim=-1)

    def density(self, x: torch.Tensor) -> torch.Tensor:
        return self.sigma_inside * torch.sigmoid(-self.sdf(x) / self.shell)

    def color(self, x: torch.Tensor) -> torch.Tensor:
        part = self.parts(x).argmin(dim=-1)
        y, z = x[:, 1], x[:, 2]
        c = {k: torch.tensor(v, dtype=x.dtype).expand(len(x), 3) for k, v in
             dict(SKIN=SKIN, HAIR=HAIR, RED=RED, WHITE=WHITE, BLUE=BLUE, JEANS=JEANS, SHOE=SHOE).items()}
        stripes = torch.where((torch.sin(y * 45.0) > 0)[:, None], c["RED"], c["WHITE"])
        patch = (z > 0.05) & ((x[:, 0]).abs() < 0.08) & (y > 1.1) & (y < 1.25)
        top = torch.where(patch[:, None], c["BLUE"], stripes)
        hair = (y > 1.62) | ((z < -0.02) & (y > 1.5))
        head = torch.where(hair[:, None], c["HAIR"], c["SKIN"])
        legs = torch.where((y < 0.16)[:, None], c["SHOE"], c["JEANS"])
        out = torch.where((part == 0)[:, None], top, legs)
        out = torch.where((part == 1)[:, None], head, out)
        return torch.where((part >= 4)[:, None], c["SKIN"], out)

    def forward(self, x: torch.Tensor):
        return self.density(x), self.color(x)

    def normals(self, x: torch.Tensor, create_graph: bool = False) -> torch.Tensor:
        with torch.enable_grad():
            xg = x.detach().requires_grad_(True)
            (g,) = torch.autograd.grad(self.sdf(xg).sum(), xg, create_graph=create_graph)
        return g / g.norm(dim=-1, keepdim=True).clamp(min=1e-8)

    def mesh(self, resolution: int = 96):
        """The figure's surface (vertices, faces) by marching cubes of its signed distance."""
        import trimesh
        from skimage.measure import marching_cubes

        lo, hi = self.bbox_min.double().numpy(), self.bbox_max.double().numpy()
        n = np.maximum(8, np.ceil(resolution * (hi - lo) / (hi - lo).max())).astype(int)
        axes = [np.linspace(lo[d], hi[d], n[d]) for d in range(3)]
        pts = torch.tensor(np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3), dtype=torch.float32)
        vol = self.sdf(pts).reshape(*n).numpy()
        verts, faces, _, _ = marching_cubes(vol, 0.0, spacing=tuple((hi - lo) / (n - 1)))
        mesh = trimesh.Trimesh(verts + lo, faces, process=False)
        if mesh.volume < 0:
            mesh.invert()
        return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def gt_cameras(size: int, azimuths=(0, 90, 180, 270), radius: float = 3.0, fov_deg: float = 40.0) -> list[Camera]:
    """The GT protocol's yaw views around the figure's centre."""
    return [Camera.orbit(az, 0.0, radius, fov_deg, size, size, target=(0.0, 0.88, 0.0)) for az in azimuths]


@torch.no_grad()
def gt_views(size: int, cameras=None, step: float = 0.003):
    """Ground-truth images (V, H, W, 3) and masks (V, H, W) of the stand-in, rendered finely."""
    from pfavatar.nerf.config import OccupancyConfig, RenderConfig
    from pfavatar.nerf.occupancy import OccupancyGrid
    from pfavatar.nerf.render import render

    field = StandinField()
    occupancy = OccupancyGrid(OccupancyConfig(resolution=96, threshold=0.1, dilation=2), field=field)
    occupancy.fill_from_field(field, samples_per_cell=1, generator=torch.Generator().manual_seed(0))
    cfg = RenderConfig(step_size=step, max_steps=2048, early_stop_transmittance=1e-4)
    cams = cameras or gt_cameras(size)
    outs = [render(field, occupancy, c, torch.zeros(3), cfg) for c in cams]
    opacity = torch.stack([o["opacity"] for o in outs]).clamp(0, 1)
    rgb = torch.stack([o["rgb"] for o in outs]) / opacity.clamp(min=1e-6)[..., None]  # un-premultiply
    return cams, rgb.clamp(0, 1), opacity
