"""Colours for the surface no trained photo saw: carried within a garment, averaged, and learned."""

import numpy as np
import torch

from pfavatar.avatar.album_term import AlbumConfig, AlbumTerm
from pfavatar.avatar.surface_fill import SurfaceFill, fill_colours
from pfavatar.avatar.trainer import BoothAvatar, BoothAvatarConfig, TrainConfig, WeightsConfig
from pfavatar.body.outfit_regions import outfit_mask


def test_the_unseen_back_takes_its_own_garments_colour(body):
    """Front seen: a red top over blue trousers and green shoes; the back of each is filled with
    its own garment's colour, never a neighbour's, and the seen front keeps its colours."""
    v = body.vertices.numpy()
    regions = {name: outfit_mask(body, name).numpy() for name in ("upper_body", "lower_body", "shoes")}
    colours = np.full((len(v), 3), 0.5)
    for name, rgb in zip(regions, ([1, 0, 0], [0, 0, 1], [0, 1, 0])):
        colours[regions[name]] = rgb
    seen = v[:, 2] > np.median(v[:, 2])
    fill = fill_colours(body, colours, seen, smooth=0.05)
    for name, rgb in zip(regions, ([1, 0, 0], [0, 0, 1], [0, 1, 0])):
        back = regions[name] & ~seen
        assert back.sum() > 50
        assert np.abs(fill[back] - rgb).max() < 1e-6, name
    assert np.abs(fill[seen] - colours[seen]).max() < 1e-6  # one colour per garment: smoothing keeps it


def test_a_pattern_fills_with_its_mean_colour(body):
    """Vertical black and white stripes 2 cm wide on the seen front of the top: the unseen back
    is filled with about their mean, which predicts an unseen pattern best; unsmoothed, it would
    copy one stripe's colour or the other's."""
    v = body.vertices.numpy()
    top = outfit_mask(body, "upper_body").numpy()
    colours = np.full((len(v), 3), 0.5)
    colours[top] = (np.floor(v[top, 0] / 0.02) % 2)[:, None]
    seen = v[:, 2] > np.median(v[:, 2])
    back = top & ~seen & (np.abs(v[:, 0]) < 0.12)  # the trunk's back
    smoothed = fill_colours(body, colours, seen, smooth=0.05)[back].mean(1)
    raw = fill_colours(body, colours, seen, smooth=0.0)[back].mean(1)
    assert np.abs(smoothed - 0.5).mean() < 0.15
    assert np.abs(raw - 0.5).mean() > 0.4


def test_the_fill_term_paints_the_unseen_surface(album, small_nerf):
    """A few steps with the fill term bring the field's colour on unseen triangles towards the fill."""
    root, _, fit = album
    cfg = BoothAvatarConfig(train=TrainConfig(steps=30, resolution=32, checkpoint_every=0, validate_every=0),
                            weights=WeightsConfig(sds=0.0),
                            album=AlbumConfig(rays_per_step=64, samples_per_ray=8, surface_points_per_step=512, holdout=0,
                                              fill_weight=5.0))
    term = AlbumTerm.build(root / "samples.json", root, fit, cfg.album)
    assert isinstance(term.fill, SurfaceFill) and 0 < len(term.fill) and term.fill.seen_share < 1
    trainer = BoothAvatar(cfg, small_nerf, fit.body, album=term)
    pts, target = term.fill.sample(2048, torch.Generator().manual_seed(1))

    def error() -> float:
        with torch.no_grad():
            return float((trainer.field(pts)[1].float() - target).abs().mean())

    before = error()
    for step in range(cfg.train.steps):
        row = trainer.train_step(step, cfg.train.steps)
    assert "fill" in row
    assert error() < 0.5 * before, (before, error())
