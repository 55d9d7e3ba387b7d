"""End to end: fitting the field by a photometric loss to 4 GT views reaches a PSNR threshold.

Measured on the analytic stand-in figure (64 px, 4 views at 0/90/180/270, batch 2048 rays, seed 0):
from the mesh-initialized field (about 17-19 dB) to about 33-37 dB after 100 steps and 41-44 dB
after 200. The threshold, 30 dB mean after 100 steps, leaves a margin for platform differences.
"""

from __future__ import annotations

import pytest
import torch

from pfavatar.nerf.field import AvatarField
from pfavatar.testing.view_fit import fit_views, view_psnrs
from pfavatar.nerf.occupancy import OccupancyGrid

STEPS, THRESHOLD_DB = 100, 30.0


@pytest.mark.slow
def test_fit_to_four_views_reaches_psnr(small_cfg, standin_mesh, standin_gt):
    cams, images, masks = standin_gt
    torch.manual_seed(0)
    field = AvatarField(small_cfg.field)
    field.init_from_mesh(*standin_mesh)
    occ = OccupancyGrid(small_cfg.occupancy, field=field)
    occ.fill_from_field(field, samples_per_cell=2, generator=torch.Generator().manual_seed(0))
    before = view_psnrs(field, occ, cams, images, masks, cfg=small_cfg)
    losses = fit_views(field, occ, cams, images, masks, small_cfg, steps=STEPS, batch_rays=2048, seed=0)
    after = view_psnrs(field, occ, cams, images, masks, cfg=small_cfg)
    print(f"PSNR before {before}, after {STEPS} steps {after}")
    assert sum(losses[-10:]) < 0.2 * sum(losses[:10])
    assert min(after) > max(before) + 8
    assert sum(after) / len(after) >= THRESHOLD_DB
