"""Occupancy grid over the field's bounding box, for empty-space skipping (Instant-NGP style).

Each cell keeps an EMA of the maximum density seen at random points inside it; a cell is
occupied when that exceeds min(threshold, mean). Occupied cells are dilated so that a thin
structure between samples, or density the field is growing at the border, is never culled.
"""

from __future__ import annotations

import torch
from torch import nn

from pfavatar.nerf.config import OccupancyConfig
from pfavatar.nerf.field import grid_shape


class OccupancyGrid(nn.Module):
    """Boolean cells over [bbox_min, bbox_max]; `occupied_at(points)` is a cheap lookup."""

    def __init__(self, cfg: OccupancyConfig | None = None, bbox=None, field=None):
        super().__init__()
        self.cfg = cfg = cfg or OccupancyConfig()
        if bbox is None:
            if field is None:
                raise ValueError("OccupancyGrid needs a bbox or a field")
            bbox = getattr(field, "host_bbox", None) or (field.bbox_min.tolist(), field.bbox_max.tolist())
        self.register_buffer("bbox_min", torch.tensor(bbox[0], dtype=torch.float32))
        self.register_buffer("bbox_max", torch.tensor(bbox[1], dtype=torch.float32))
        shape = grid_shape(bbox[0], bbox[1], cfg.resolution)
        self.register_buffer("density_ema", torch.zeros(shape))
        self.register_buffer("occupied", torch.ones(shape, dtype=torch.bool))  # all occupied until updated
        self.register_buffer("updates", torch.zeros((), dtype=torch.long))

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(self.occupied.shape)

    @property
    def cell_size(self) -> torch.Tensor:
        return (self.bbox_max - self.bbox_min) / torch.tensor(self.shape, dtype=torch.float32, device=self.bbox_min.device)

    def occupied_fraction(self) -> float:
        return float(self.occupied.float().mean())

    def cell_index(self, points: torch.Tensor) -> torch.Tensor:
        """Flat cell index of world points (..., 3), clamped into the grid."""
        shape = torch.tensor(self.shape, device=points.device)
        ijk = ((points - self.bbox_min.to(points.dtype)) / self.cell_size.to(points.dtype)).long()
        ijk = torch.minimum(ijk.clamp(min=0), shape - 1)
        return (ijk[..., 0] * shape[1] + ijk[..., 1]) * shape[2] + ijk[..., 2]

    def occupied_at(self, points: torch.Tensor) -> torch.Tensor:
        return self.occupied.reshape(-1)[self.cell_index(points)]

    @torch.no_grad()
    def update(self, field, step: int = 0, generator: torch.Generator | None = None, chunk: int = 1 << 16) -> None:
        """Re-evaluate the field's density at one random point per cell (all cells during warm-up,
        a random quarter afterwards), decay the EMA, and rebuild the occupied mask."""
        device = self.bbox_min.device
        n = self.density_ema.numel()
        cells = torch.arange(n)
        if step >= self.cfg.warmup_steps:  # drawn and selected on the host (CPU generator: same draws everywhere)
            cells = cells[torch.rand(n, generator=generator) < 0.25]
        cells = cells.to(device)
        sx, sy, sz = self.shape
        ijk = torch.stack([cells // (sy * sz), (cells // sz) % sy, cells % sz], dim=-1).float()
        jitter = torch.rand(ijk.shape, generator=generator).to(device)
        points = self.bbox_min + (ijk + jitter) * self.cell_size
        dens = torch.cat([field.density(points[i : i + chunk]) for i in range(0, len(points), chunk)]).float()
        ema = self.density_ema.reshape(-1) * self.cfg.decay
        ema[cells] = torch.maximum(ema[cells], dens)
        self.density_ema = ema.reshape(self.shape)
        self._rebuild()
        self.updates += 1

    @torch.no_grad()
    def fill_from_field(self, field, samples_per_cell: int = 8, generator: torch.Generator | None = None) -> None:
        """Initial grid: the max density over several random points per cell (no decay)."""
        self.density_ema.zero_()
        for _ in range(samples_per_cell):
            self.density_ema /= self.cfg.decay  # cancel update()'s decay: a pure running max
            self.update(field, step=0, generator=generator)

    def _rebuild(self) -> None:
        ema = self.density_ema
        occ = ema > ema.mean().clamp(max=self.cfg.threshold)  # on the device: no host sync
        d = self.cfg.dilation
        if d > 0:
            occ = nn.functional.max_pool3d(occ[None, None].float(), 2 * d + 1, stride=1, padding=d)[0, 0] > 0
        self.occupied = occ
