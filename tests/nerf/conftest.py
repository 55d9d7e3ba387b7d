"""Shared NeRF fixtures: a tiny field config, the stand-in figure's mesh and GT views (built once)."""

from __future__ import annotations

import pytest
import torch

from pfavatar.nerf.config import FieldConfig, HashGridConfig, NerfConfig, RenderConfig


@pytest.fixture(scope="session")
def small_cfg() -> NerfConfig:
    """A CPU-test-sized field (8 levels, 2**14 entries) and a 1 cm render step."""
    grid = HashGridConfig(n_levels=8, log2_table_size=14, base_resolution=16, max_resolution=512)
    return NerfConfig(field=FieldConfig(hash_grid=grid, hidden_dim=32), render=RenderConfig(step_size=0.01))


@pytest.fixture(scope="session")
def standin_mesh():
    from pfavatar.testing.standin import StandinField

    return StandinField().mesh(64)


@pytest.fixture(scope="session")
def standin_gt():
    """(cameras, images (4, 64, 64, 3), masks (4, 64, 64)) at azimuths 0/90/180/270."""
    from pfavatar.testing.standin import gt_views

    torch.manual_seed(0)
    return gt_views(64)


@pytest.fixture()
def body_field(small_cfg, standin_mesh):
    """An untrained field initialized from the stand-in mesh, with its occupancy grid."""
    from pfavatar.nerf.field import AvatarField
    from pfavatar.nerf.occupancy import OccupancyGrid

    torch.manual_seed(0)
    field = AvatarField(small_cfg.field)
    field.init_from_mesh(*standin_mesh)
    occ = OccupancyGrid(small_cfg.occupancy, field=field)
    occ.fill_from_field(field, samples_per_cell=2, generator=torch.Generator().manual_seed(0))
    return field, occ
