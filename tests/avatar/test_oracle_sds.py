"""The SDS machinery end to end without pretrained weights: an oracle noise predictor whose x0
estimate is the ground-truth render for the sampled camera must distil a field that matches the
subject's held-out GT-protocol views."""

import numpy as np
import pytest
import torch

from oracle import PixelGuidance, oracle_predictor
from pfavatar.avatar.sds import SDSConfig
from pfavatar.avatar.trainer import BoothAvatar, BoothAvatarConfig, TrainConfig, WeightsConfig, render_cameras
from pfavatar.avatar.geo import GeoConfig
from pfavatar.body.camera import Camera
from pfavatar.body.render import render_mesh
from pfavatar.body.sampler import CameraSamplerConfig, PartZoom
from pfavatar.evaluate.metrics import psnr


RES = 32
STEPS = 60
# Measured (CPU, seed 0): 19.4 dB at the body-only initialisation (untrained colour MLP), 25.5 dB after 60 oracle steps.
THRESHOLD_DB = 23.0


def gt_render(body, colors, camera, bg):
    r = render_mesh(camera, body.vertices, body.faces, vertex_colors=colors, light=None, background=tuple(bg.tolist()))
    return torch.from_numpy(r.rgb).permute(2, 0, 1)[None]


def held_out(body, colors):
    top = float(body.vertices[:, 1].max())
    cams = [Camera.orbit(az, 0.0, 3.0, 40, RES, RES, target=(0, 0.5 * top, 0)) for az in (0, 90, 180, 270)]
    return cams, [gt_render(body, colors, c, torch.ones(3))[0].permute(1, 2, 0).numpy() for c in cams]


def mean_psnr(trainer, cams, gts):
    views = render_cameras(trainer.field, trainer.occupancy, cams, trainer.nerf_cfg)
    return float(np.mean([psnr(v["composite"], g) for v, g in zip(views, gts)]))


@pytest.mark.slow
def test_oracle_guidance_distils_the_subject(body, small_nerf, outfit_colors, tmp_path):
    colors = outfit_colors
    betas = torch.linspace(0.00085**0.5, 0.012**0.5, 1000) ** 2
    abar = torch.cumprod(1 - betas, 0)
    cfg = BoothAvatarConfig(
        train=TrainConfig(steps=STEPS, lr=0.02, resolution=float(RES), unet_resolution=RES, checkpoint_every=0,
                          validate_every=0),
        sds=SDSConfig(guidance_scale=1.0, t_max=0.6, weighting="sds"),
        geo=GeoConfig(enabled=False),
        weights=WeightsConfig(sds=1.0),
        camera=CameraSamplerConfig(width=RES, height=RES, face=PartZoom(0.0), hands=PartZoom(0.0), feet=PartZoom(0.0)),
    )

    class OracleBoothAvatar(BoothAvatar):
        def predictor(self, sample, size, bg):
            x_gt = gt_render(body, colors, sample.camera.resized(size, size), bg) * 2 - 1
            return oracle_predictor(x_gt, abar)

    trainer = OracleBoothAvatar(cfg, small_nerf, body, guidance=PixelGuidance(abar))
    cams, gts = held_out(body, colors)
    before = mean_psnr(trainer, cams, gts)
    trainer.train(work=tmp_path)
    after = mean_psnr(trainer, cams, gts)
    print(f"oracle SDS: PSNR {before:.2f} -> {after:.2f} dB")
    assert after > THRESHOLD_DB and after > before + 3.0
