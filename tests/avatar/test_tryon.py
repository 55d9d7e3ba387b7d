"""Try-on restricted to a region: with a predictor that pulls every render towards one colour,
the region takes it and the rest of the avatar stays as it was."""

import pytest
import torch

from pfavatar.avatar.geo import GeoConfig
from oracle import PixelGuidance, oracle_predictor
from pfavatar.avatar.sds import SDSConfig
from pfavatar.avatar.trainer import BoothAvatarConfig, TrainConfig, init_field, render_cameras
from pfavatar.avatar.tryon import EditConfig, TryOn, TryOnConfig, TryOnWeights, PreserveConfig, region_change, region_projection
from pfavatar.body.camera import Camera
from pfavatar.body.outfit_regions import OUTFIT_REGIONS, outfit_mask
from pfavatar.body.sampler import CameraSamplerConfig, PartZoom
from pfavatar.config import from_dict
from pfavatar.errors import ConfigError
from pfavatar.nerf.occupancy import OccupancyGrid

RES = 32


def test_outfit_regions_are_disjoint_and_where_expected(body):
    masks = {r: outfit_mask(body, r) for r in OUTFIT_REGIONS}
    assert all(m.sum() > 300 for m in masks.values())
    assert int(torch.stack(list(masks.values())).sum(0).max()) == 1
    height = {r: float(body.vertices[m, 1].median()) for r, m in masks.items()}
    assert height["shoes"] < height["lower_body"] < height["upper_body"] < height["hair"]


def test_tryon_config_names_bad_keys():
    with pytest.raises(ConfigError, match="tryon.edits.x.region"):
        from_dict(TryOnConfig, {"edits": {"x": {"prompt": "a hat", "region": "hat"}}}, prefix="tryon")
    with pytest.raises(ConfigError, match="prompt must not be empty"):
        from_dict(TryOnConfig, {"edits": {"x": {"prompt": " "}}}, prefix="tryon")
    with pytest.raises(ConfigError, match="safe identifier"):
        from_dict(TryOnConfig, {"edits": {"a/b": {"prompt": "a hat"}}}, prefix="tryon")


def test_edit_changes_the_region_and_preserves_the_rest(body, small_nerf, tmp_path):
    torch.manual_seed(0)
    field = init_field(small_nerf, body)
    occupancy = OccupancyGrid(small_nerf.occupancy, field=field)
    occupancy.update(field)
    booth = BoothAvatarConfig(
        sds=SDSConfig(guidance_scale=1.0, t_max=0.6), geo=GeoConfig(enabled=False),
        camera=CameraSamplerConfig(width=RES, height=RES, face=PartZoom(0.0), hands=PartZoom(0.0), feet=PartZoom(0.0)),
    )
    cfg = TryOnConfig(train=TrainConfig(steps=30, lr=0.02, resolution=float(RES), unet_resolution=RES, checkpoint_every=0,
                                        validate_every=0), weights=TryOnWeights(preserve=10.0),
                      preserve=PreserveConfig(num_points=8000, batch=2048))
    betas = torch.linspace(0.00085**0.5, 0.012**0.5, 1000) ** 2
    abar = torch.cumprod(1 - betas, 0)
    target = torch.tensor([1.0, -1.0, 1.0]).view(1, 3, 1, 1)  # magenta, in [-1, 1]

    class MagentaTryOn(TryOn):
        def predictor(self, sample, size, bg):
            return oracle_predictor(target.expand(1, 3, size, size), abar)

    top = float(body.vertices[:, 1].max())
    cams = [Camera.orbit(az, 0.0, 3.0, 40, 48, 48, target=(0, 0.5 * top, 0)) for az in (0, 90, 180, 270)]
    before = render_cameras(field, occupancy, cams, small_nerf)
    trainer = MagentaTryOn(cfg, EditConfig(prompt="wearing a magenta top", region="upper_body"), booth, small_nerf, body,
                           start=(field, occupancy), guidance=PixelGuidance(abar))
    assert "wearing a magenta top" in trainer.prompt_for("front", "body")
    trainer.train(work=tmp_path)
    after = render_cameras(trainer.field, trainer.occupancy, cams, small_nerf)
    masks = [region_projection(b, c, trainer.region) | region_projection(a, c, trainer.region)
             for b, a, c in zip(before, after, cams)]
    change = region_change([v["composite"] for v in before], [v["composite"] for v in after], masks)
    print(change)
    assert change["region_pixels"] > 100
    assert change["inside_mean_abs"] > 0.1
    assert change["outside_mean_abs"] < 0.01
