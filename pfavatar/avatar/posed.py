"""The canonical avatar rendered in any body pose.

`PosedField` looks like a field to the volume renderer (`pfavatar.nerf.render`): its box is
the posed body's, and each query point is carried to canonical space by
`pfavatar.body.posed_space.PosedSpace` before the canonical field is evaluated; points beyond
the cut-off, or landing in empty cells of the canonical occupancy grid, are empty. `PosedOccupancy` gives the renderer empty-space skipping in posed
space: a posed cell is occupied when it lies near the posed surface and its centre maps to an
occupied cell of the canonical grid (then dilated, so nothing between cell centres is lost).
So one renderer serves the canonical turntable, animation and reenactment.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np
import torch
from annotated_types import Ge, Interval
from torch import nn

from pfavatar.body.posed_space import PosedSpace
from pfavatar.config import NonNegative
from pfavatar.nerf.field import AvatarField, grid_shape


@dataclass(frozen=True)
class PosedRenderConfig:
    """How posed space maps to the canonical avatar."""

    max_distance: Annotated[float, Interval(gt=0, le=0.5)] = 0.08  # posed points farther than this from the posed body surface are empty (m)
    round_trip_tolerance: NonNegative = 0.0  # > 0: drop points whose canonical image does not skin back within this (m; touching parts)
    occupancy_resolution: Annotated[int, Ge(4)] = 64  # posed-space occupancy cells along the longest side of the posed body's box


class PosedField(nn.Module):
    """The canonical field seen through a posed body: same interface as `AvatarField`."""

    normals = AvatarField.normals  # -grad(density) in posed space, through the (locally affine) mapping

    def __init__(self, field: nn.Module, space: PosedSpace, canonical_occupancy=None):
        """With `canonical_occupancy`, mapped points in its empty cells skip the field (as canonical rendering does)."""
        super().__init__()
        self.canonical, self.space, self.canonical_occupancy = field, space, canonical_occupancy
        lo, hi = space.bounds
        device = field.bbox_min.device  # rendered where the canonical field lives
        self.register_buffer("bbox_min", torch.tensor(lo, dtype=torch.float32, device=device))
        self.register_buffer("bbox_max", torch.tensor(hi, dtype=torch.float32, device=device))
        self.host_bbox = (tuple(map(float, lo)), tuple(map(float, hi)))

    def _query(self, x: torch.Tensor, with_color: bool):
        m = self.space.to_canonical(x.detach().cpu().numpy())
        valid = torch.as_tensor(m.valid, device=x.device)
        canon = m.apply(x)
        if self.canonical_occupancy is not None:
            valid = valid & self.canonical_occupancy.occupied_at(canon.detach())
        canon = canon[valid]
        sigma = torch.zeros(len(x), device=x.device)
        rgb = torch.zeros(len(x), 3, device=x.device)
        if with_color:
            s, c = self.canonical(canon)
            rgb = rgb.to(c.dtype).index_put((valid.nonzero()[:, 0],), c)
        else:
            s = self.canonical.density(canon)
        sigma = sigma.to(s.dtype).index_put((valid.nonzero()[:, 0],), s)
        return sigma, rgb

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self._query(x, True)

    def density(self, x: torch.Tensor) -> torch.Tensor:
        return self._query(x, False)[0]


class PosedOccupancy:
    """Posed-space occupancy: cells near the posed surface whose centre maps into occupied canonical cells."""

    def __init__(self, space: PosedSpace, canonical_occupancy, resolution: int = 64, dilation: int = 1):
        lo, hi = space.bounds
        self.shape = grid_shape(lo, hi, resolution)
        self.bbox_min = torch.tensor(lo, dtype=torch.float32)
        self.cell = torch.tensor((hi - lo) / np.array(self.shape), dtype=torch.float32)
        axes = [lo[d] + (np.arange(self.shape[d]) + 0.5) * float(self.cell[d]) for d in range(3)]
        centres = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        half_diagonal = 0.5 * float(self.cell.norm())
        m = space.to_canonical(centres, space.max_distance + half_diagonal)
        occ = m.valid
        if canonical_occupancy is not None and occ.any():
            canon = torch.as_tensor(m.apply(centres)[occ], dtype=torch.float32)
            occ[occ] = canonical_occupancy.occupied_at(canon.to(canonical_occupancy.bbox_min.device)).cpu().numpy()
        grid = torch.as_tensor(occ.reshape(self.shape))
        if dilation > 0:
            grid = nn.functional.max_pool3d(grid[None, None].float(), 2 * dilation + 1, stride=1, padding=dilation)[0, 0] > 0
        self.occupied = grid

    def occupied_fraction(self) -> float:
        return float(self.occupied.float().mean())

    def occupied_at(self, points: torch.Tensor) -> torch.Tensor:
        shape = torch.tensor(self.shape, device=points.device)
        ijk = ((points - self.bbox_min.to(points.device)) / self.cell.to(points.device)).long()
        inside = ((ijk >= 0) & (ijk < shape)).all(-1)
        ijk = torch.minimum(ijk.clamp(min=0), shape - 1)
        flat = (ijk[..., 0] * shape[1] + ijk[..., 1]) * shape[2] + ijk[..., 2]
        return self.occupied.to(points.device).reshape(-1)[flat] & inside


def posed_avatar(field: nn.Module, canonical_occupancy, body, pose, cfg: PosedRenderConfig = PosedRenderConfig()):
    """(PosedField, PosedOccupancy) of the canonical avatar in `pose`: hand both to `pfavatar.nerf.render.render`."""
    space = PosedSpace.of(body, pose, cfg.max_distance, cfg.round_trip_tolerance)
    posed = PosedField(field, space, canonical_occupancy)
    dilation = canonical_occupancy.cfg.dilation if canonical_occupancy is not None else 1
    return posed, PosedOccupancy(space, canonical_occupancy, cfg.occupancy_resolution, dilation)
