"""The album term on a tiny synthetic album: a few steps raise the avatar's in-mask PSNR."""


import numpy as np
import pytest
import torch

from pfavatar.avatar import album_term
from pfavatar.avatar.album_term import AlbumConfig, AlbumTerm
from pfavatar.avatar.surface_fill import seen_colours
from pfavatar.avatar.photo_rays import PhotoSource
from pfavatar.avatar.render import load_gt, protocol_cameras, score_views
from pfavatar.avatar.trainer import BoothAvatar, BoothAvatarConfig, TrainConfig, WeightsConfig, render_cameras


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
        return score_views(views, gts)["mean"]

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


def test_holdout_keeps_the_only_view_of_a_side(album):
    """Held out are photos the others cover best, never the one view of the back."""
    from dataclasses import replace

    from pfavatar.body.camera import Camera
    from pfavatar.body.coverage import redundant_photos
    from pfavatar.body.album_fit import AlbumFit

    _, _, fit = album
    photo = fit.photos[0]
    cams = {"a_front": 5, "b_back": 180, "c_front": -10, "d_front": 15}  # spaced evenly by id, b_back would go
    photos = [replace(photo, id=i, camera=Camera.orbit(az, 5, 3.0, 45, 96, 128, target=(0, 0.9, 0))) for i, az in cams.items()]
    album3 = AlbumFit(fit.body, photos)
    masks = {i: np.ones((128, 96), np.float32) for i in cams}
    held = redundant_photos(album3, masks, 2)
    assert len(held) == 2 and "b_back" not in held
    assert redundant_photos(album3, masks, 2) == held  # deterministic
    assert len(redundant_photos(album3, masks, 3)) == 2 and redundant_photos(album3, masks, 0) == []  # two are left to train on
    close = AlbumFit(fit.body, [replace(p, facing={"close_up": True}) if p.id == held[0] else p for p in photos])
    instead = redundant_photos(close, masks, 2)  # a face close-up is held out only when nothing else can be
    assert len(instead) == 2 and held[0] not in instead and "b_back" not in instead
    every = AlbumFit(fit.body, [replace(p, facing={"close_up": True}) for p in photos])
    assert redundant_photos(every, masks, 2) == held


def test_named_holdout_photos_are_the_ones_held_out_and_a_photo_the_fit_dropped_is_refused(album):
    """Two fits of one album choose their held-out photos each after its own coverage: naming
    them holds out the same photos for both; naming a photo the fit does not use is a config error."""
    from pfavatar.errors import ConfigError

    root, _, fit = album
    ids = sorted(p.id for p in fit.photos)
    term = AlbumTerm.build(root / "samples.json", root, fit, AlbumConfig(holdout=1, holdout_photos=(ids[2], ids[0])))
    assert sorted(r["id"] for r in term.report if r.get("holdout")) == [ids[0], ids[2]]
    assert {e.id for e in term.entries} == set(ids) - {ids[0], ids[2]}
    fit.photos[0].used, fit.photos[0].reason = False, "silhouette IoU 0.40 < min_silhouette_iou 0.6"
    try:
        with pytest.raises(ConfigError, match=f"holdout_photos: photo '{fit.photos[0].id}'.*silhouette IoU"):
            AlbumTerm.build(root / "samples.json", root, fit, AlbumConfig(holdout_photos=(fit.photos[0].id,)))
        with pytest.raises(ConfigError, match="'nope'.*not in the album"):
            AlbumTerm.build(root / "samples.json", root, fit, AlbumConfig(holdout_photos=("nope",)))
    finally:
        fit.photos[0].used, fit.photos[0].reason = True, ""


def test_held_out_photos_never_reach_the_album_terms(album, small_nerf, monkeypatch):
    """Every ray and surface point a step draws, and every colour the fill term carries, comes
    from a trained photo's source, never a held-out one's."""
    root, _, fit = album
    drawn = []
    for name in ("rays", "surface"):
        original = getattr(PhotoSource, name)

        def spy(self, *args, _original=original, **kwargs):
            drawn.append(id(self))
            return _original(self, *args, **kwargs)

        monkeypatch.setattr(PhotoSource, name, spy)
    filled_from = []

    def seen_spy(num_vertices, faces, sources):
        filled_from.extend(id(s) for s in sources)
        return seen_colours(num_vertices, faces, sources)

    monkeypatch.setattr(album_term, "seen_colours", seen_spy)
    term = AlbumTerm.build(root / "samples.json", root, fit, AlbumConfig(holdout=1, rays_per_step=64, samples_per_ray=8,
                                                                       surface_points_per_step=64, fill_weight=1.0))
    held = [r["id"] for r in term.report if r.get("holdout")]
    trained = {e.id for e in term.entries}
    assert len(held) == 1 and len(trained) == 3 and not trained & set(held)
    source_of = {id(e.source): e.id for e in term.entries}
    assert {source_of.get(d) for d in filled_from} == trained  # the fill's colours: trained photos' only
    cfg = BoothAvatarConfig(train=TrainConfig(steps=6, resolution=32, checkpoint_every=0, validate_every=0),
                            weights=WeightsConfig(sds=0.0), album=term.cfg)
    trainer = BoothAvatar(cfg, small_nerf, fit.body, album=term)
    for step in range(cfg.train.steps):
        trainer.train_step(step, cfg.train.steps)
    assert {source_of.get(d) for d in drawn} == trained  # every draw from a trained photo's source
    assert len(term.params.colour_gain) == 3  # no colour transform for a held-out photo



def test_pixels_by_a_seam_give_no_colour_to_the_album_terms(album):
    """With an edge margin, repainting the untrusted person pixels leaves the photometric term
    unchanged, while repainting trusted ones changes it (the surface-colour term never holds
    untrusted pixels: tests/avatar/test_photo_rays.py)."""
    root, _, fit = album
    cfg = AlbumConfig(holdout=0, edge_margin=0.03, rays_per_step=512, prior_weight=0.0)
    term = AlbumTerm.build(root / "samples.json", root, fit, cfg)

    def field_fn(pts):
        return torch.full((len(pts),), 50.0), torch.full((len(pts), 3), 0.5)

    def terms():
        return float(term.loss(field_fn, torch.Generator().manual_seed(3))["photo"].detach())

    before = terms()
    for e in term.entries:
        e.source.image[torch.as_tensor(~e.source.trusted)] = 255
    assert abs(terms() - before) <= 1e-6 * before
    assert any((~e.source.trusted[e.source.person_idx]).any() for e in term.entries)  # some person pixels were distrusted
    for e in term.entries:
        e.source.image[torch.as_tensor(e.source.trusted)] = 0
    assert terms() > before * 1.1


def test_the_colour_losses_settle_at_the_mean_and_the_median_of_disagreeing_photos(album):
    """Four photos that disagree about one colour: with the same vote each, l2 trains the avatar
    to their mean and l1 to a value between the middle two (the per-channel median); under
    `photo_vote: area`, l2 trains it to their mean weighted by the surface each photo shows."""
    from dataclasses import replace

    from pfavatar.avatar.photo_params import AppearanceConfig

    root, _, fit = album
    shades = [0.1, 0.2, 0.3, 0.9]
    settled = {}
    for kind, vote in (("l2", "pixels"), ("l1", "pixels"), ("l2", "area")):
        cfg = AlbumConfig(holdout=0, colour_loss=kind, photo_vote=vote, rays_per_step=8, surface_points_per_step=512,
                          prior_weight=0.0, appearance=replace(AppearanceConfig(), mode="off"))
        term = AlbumTerm.build(root / "samples.json", root, fit, cfg)
        assert len(term.entries) == len(shades)
        for e, shade in zip(term.entries, shades):
            e.source.image[:] = e.source.surface_rgb[:] = round(shade * 255)
        colour = torch.full((3,), 0.5, requires_grad=True)
        opt = torch.optim.Adam([colour], lr=0.02)
        gen = torch.Generator().manual_seed(0)

        def field_fn(pts):
            return torch.full((len(pts),), 50.0), colour.expand(len(pts), 3)

        for _ in range(150):
            opt.zero_grad()
            term.loss(field_fn, gen)["surface"].backward()
            opt.step()
        settled[kind, vote] = colour.detach()
        votes = term.vote
    assert torch.allclose(settled["l2", "pixels"], torch.tensor(sum(shades) / 4), atol=0.03), settled
    assert ((settled["l1", "pixels"] > 0.19) & (settled["l1", "pixels"] < 0.31)).all(), settled
    voted = float((votes * torch.tensor(shades)).sum() / votes.sum())
    assert abs(voted - sum(shades) / 4) > 0.02  # the photos show different amounts of surface
    assert torch.allclose(settled["l2", "area"], torch.tensor(voted), atol=0.01), (settled, voted)


def test_each_photo_votes_by_the_surface_it_shows():
    """A close-up whose many pixels all fall on a quarter of the surface a full-body photo shows
    votes a quarter as much per sample under `area`, and the same under `pixels`."""
    from types import SimpleNamespace

    from pfavatar.avatar.album_term import photo_votes

    g = np.stack(np.meshgrid(np.arange(5.0), np.arange(5.0)), -1).reshape(-1, 2)
    verts = np.concatenate([g, np.zeros((25, 1))], 1)
    faces = np.array([[r * 5 + c, r * 5 + c + 1, r * 5 + c + 5] for r in range(4) for c in range(4)])
    space = SimpleNamespace(canonical_vertices=verts, faces=faces)
    full = SimpleNamespace(space=space, surface_face=np.arange(16).repeat(10))
    close = SimpleNamespace(space=space, surface_face=np.arange(4).repeat(400))  # 10x the pixels on a quarter of it
    votes = photo_votes([full, close], "area")
    assert votes.mean() == pytest.approx(1.0) and votes[0] / votes[1] == pytest.approx(4.0)
    assert photo_votes([full, close], "pixels").tolist() == [1.0, 1.0]


def test_a_close_up_kept_to_the_head_draws_fewer_rays_and_says_so(album):
    root, _, fit = album
    one = fit.photos[0].id
    fit.photos[0].facing["close_up"] = True
    try:
        whole = AlbumTerm.build(root / "samples.json", root, fit, AlbumConfig(holdout=0))
        head = AlbumTerm.build(root / "samples.json", root, fit, AlbumConfig(holdout=0, close_ups="head"))
    finally:
        del fit.photos[0].facing["close_up"]
    rows = {r["id"]: r for r in head.report}
    assert rows[one]["taught"] == "head" and all("taught" not in r for i, r in rows.items() if i != one)
    assert rows[one]["person_rays"] < 0.5 * {r["id"]: r for r in whole.report}[one]["person_rays"]
