"""The album term on a tiny synthetic album: a few steps raise the avatar's in-mask PSNR."""


import numpy as np
import torch

from pfavatar.avatar.album_term import AlbumConfig, AlbumTerm, holdout_ids
from pfavatar.avatar.photo_rays import PhotoSource
from pfavatar.avatar.render import load_gt, protocol_cameras
from pfavatar.avatar.trainer import BoothAvatar, BoothAvatarConfig, TrainConfig, WeightsConfig, render_cameras
from pfavatar.evaluate.metrics import evaluate_views


def test_album_term_raises_in_mask_psnr(album, small_nerf):
    root, out, fit = album
    cfg = BoothAvatarConfig(train=TrainConfig(steps=40, resolution=32, checkpoint_every=0, validate_every=0),
                            weights=WeightsConfig(sds=0.0), album=AlbumConfig(rays_per_step=256, surface_points_per_step=1024, holdout=0))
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
    assert {"photo", "surface", "silhouette", "opacity", "appearance"} <= set(row)
    assert after["psnr_masked"] > before["psnr_masked"] + 1.0, (before, after)


def test_step_cost_does_not_depend_on_album_size(album):
    """A batch holds rays_per_step rays however many photos there are."""
    root, _, fit = album
    cfg = AlbumConfig(rays_per_step=128, photos_per_step=2, holdout=0)
    term = AlbumTerm.build(root / "samples.json", root, fit, cfg)
    b, photo = term.batch(torch.Generator().manual_seed(0))
    assert b.points.shape == (128, cfg.samples_per_ray, 3) and photo.shape == (128,)


def test_photos_the_fit_dropped_are_reported_not_used(album):
    root, _, fit = album
    fit.photos[0].used, fit.photos[0].reason = False, "silhouette IoU 0.40 < min_silhouette_iou 0.6"
    try:
        term = AlbumTerm.build(root / "samples.json", root, fit, AlbumConfig(holdout=0))
    finally:
        fit.photos[0].used, fit.photos[0].reason = True, ""
    row = term.report[0]
    assert not row["used"] and "silhouette IoU" in row["reason"] and len(term.entries) == 3


def test_holdout_choice_is_even_and_deterministic():
    ids = [f"img_{i:04d}" for i in range(12, 0, -1)]
    assert holdout_ids(ids, 2) == ["img_0004", "img_0010"] and holdout_ids(ids, 0) == []
    assert holdout_ids(ids, 3) == ["img_0003", "img_0007", "img_0011"]
    assert holdout_ids(["c", "a", "b"], 2) == ["b"]  # at least two photos are left to train on


def test_held_out_photos_never_reach_the_album_terms(album, small_nerf, monkeypatch):
    """Every ray and surface point a step draws comes from a trained photo's source, never a held-out one's."""
    root, _, fit = album
    drawn = []
    for name in ("rays", "surface"):
        original = getattr(PhotoSource, name)

        def spy(self, *args, _original=original, **kwargs):
            drawn.append(id(self))
            return _original(self, *args, **kwargs)

        monkeypatch.setattr(PhotoSource, name, spy)
    term = AlbumTerm.build(root / "samples.json", root, fit, AlbumConfig(holdout=1, rays_per_step=64, samples_per_ray=8,
                                                                       surface_points_per_step=64))
    held = [r["id"] for r in term.report if r.get("holdout")]
    trained = {e.id for e in term.entries}
    assert held == holdout_ids([p.id for p in fit.photos], 1) and len(trained) == 3 and not trained & set(held)
    source_of = {id(e.source): e.id for e in term.entries}
    cfg = BoothAvatarConfig(train=TrainConfig(steps=6, resolution=32, checkpoint_every=0, validate_every=0),
                            weights=WeightsConfig(sds=0.0), album=term.cfg)
    trainer = BoothAvatar(cfg, small_nerf, fit.body, album=term)
    for step in range(cfg.train.steps):
        trainer.train_step(step, cfg.train.steps)
    assert {source_of.get(d) for d in drawn} == trained  # every draw from a trained photo's source
    assert len(term.params.colour_gain) == 3  # no colour transform for a held-out photo

