"""The album term on a tiny synthetic album: a few steps raise the avatar's in-mask PSNR."""


import numpy as np
import torch

from pfavatar.avatar.album import AlbumConfig, AlbumTerm
from pfavatar.avatar.outputs import load_gt, protocol_cameras
from pfavatar.avatar.trainer import BoothAvatar, BoothAvatarConfig, TrainConfig, WeightsConfig, render_cameras
from pfavatar.evaluate.metrics import evaluate_views


def test_album_term_raises_in_mask_psnr(album, small_nerf):
    root, out, fit = album
    cfg = BoothAvatarConfig(train=TrainConfig(steps=40, resolution=32, checkpoint_every=0, validate_every=0),
                            weights=WeightsConfig(sds=0.0), album=AlbumConfig(rays_per_step=256, surface_points_per_step=1024))
    term = AlbumTerm.build(root / "samples.json", root, fit, cfg.album)
    assert len(term.entries) == 4 and all(r["used"] for r in term.report)
    gts = load_gt(out / "gt" / "views", 96)
    cams = protocol_cameras(fit.body, 96, out / "gt" / "views")
    trainer = BoothAvatar(cfg, small_nerf, fit.body, album=term)

    def score():
        views = render_cameras(trainer.field, trainer.occupancy, cams, small_nerf)
        return evaluate_views([(v["rgb"], v["alpha"]) for v in views], gts)["mean"]

    before = score()
    for step in range(cfg.train.steps):
        row = trainer.train_step(step, cfg.train.steps)
        assert np.isfinite(row["loss"])
    after = score()
    assert {"photo", "surface", "silhouette", "opacity"} <= set(row)
    assert after["psnr_masked"] > before["psnr_masked"] + 1.0, (before, after)


def test_step_cost_does_not_depend_on_album_size(album):
    """A batch holds rays_per_step rays however many photos there are."""
    root, _, fit = album
    cfg = AlbumConfig(rays_per_step=128, photos_per_step=2)
    term = AlbumTerm.build(root / "samples.json", root, fit, cfg)
    b = term.batch(torch.Generator().manual_seed(0))
    assert b.points.shape == (128, cfg.samples_per_ray, 3)


def test_photos_the_fit_dropped_are_reported_not_used(album):
    root, _, fit = album
    fit.photos[0].used, fit.photos[0].reason = False, "silhouette IoU 0.40 < min_silhouette_iou 0.6"
    try:
        term = AlbumTerm.build(root / "samples.json", root, fit, AlbumConfig())
    finally:
        fit.photos[0].used, fit.photos[0].reason = True, ""
    row = term.report[0]
    assert not row["used"] and "silhouette IoU" in row["reason"] and len(term.entries) == 3
