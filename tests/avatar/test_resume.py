"""A run killed mid-way resumes from its last checkpoint and ends where an uninterrupted run ends."""

import torch

from pfavatar.avatar.geo import GeoConfig
from pfavatar.avatar.trainer import BoothAvatar, BoothAvatarConfig, TrainConfig


def _trainer(body, nerf):
    cfg = BoothAvatarConfig(train=TrainConfig(steps=8, checkpoint_every=3, validate_every=0, seed=3),
                            geo=GeoConfig(num_points=2000, batch=512))
    return BoothAvatar(cfg, nerf, body)


def test_killed_run_resumes_and_finishes(body, small_nerf, tmp_path):
    full = _trainer(body, small_nerf)
    full.train(tmp_path / "a")
    first = _trainer(body, small_nerf)
    first.train(tmp_path / "b", stop_after=5)  # "killed" after step 5; last checkpoint at step 3
    resumed = _trainer(body, small_nerf)
    hist = resumed.train(tmp_path / "b")
    assert resumed.step == 8 and len(hist) == 8
    for a, b in zip(full.field.parameters(), resumed.field.parameters()):
        assert torch.allclose(a, b, atol=1e-6)
    assert [r["geo"] for r in hist] == [r["geo"] for r in full.history]


def test_resume_with_sds_and_album_term_is_bit_identical(body, small_nerf, album, tmp_path):
    """The full loss (SDS through a real GuidanceModel with prompts and skeleton control, the
    album term with its per-photo colour transforms and camera corrections, L_geo): a run killed
    after step 3 and resumed ends bit-identical to an uninterrupted one, and actually used every term."""
    from pfavatar.avatar.album_term import AlbumConfig, AlbumTerm
    from pfavatar.avatar.photo_params import RefineConfig
    from pfavatar.avatar.trainer import WeightsConfig
    from pfavatar.diffusion.backends import DiffusionConfig
    from pfavatar.diffusion.guidance import GuidanceModel

    root, _, fit = album
    guidance = GuidanceModel.load(DiffusionConfig(base_model="tiny", controlnet="tiny", builtin_cache=str(tmp_path / "tiny"), device="cpu"))
    cfg = BoothAvatarConfig(train=TrainConfig(steps=6, checkpoint_every=3, validate_every=0, seed=5, resolution=16, unet_resolution=64),
                            geo=GeoConfig(num_points=500, batch=128), weights=WeightsConfig(sds=0.01),
                            album=AlbumConfig(rays_per_step=64, samples_per_ray=8, surface_points_per_step=64, refine=RefineConfig(enabled=True)))

    def trainer():
        term = AlbumTerm.build(root / "samples.json", root, fit, cfg.album)
        return BoothAvatar(cfg, small_nerf, fit.body, guidance=guidance, album=term, class_word="woman")

    full = trainer()
    full.train(tmp_path / "a")
    trainer().train(tmp_path / "b", stop_after=4)
    resumed = trainer()
    steps_run = []
    step = resumed.train_step
    resumed.train_step = lambda *a: (steps_run.append(a[0]), step(*a))[1]
    hist = resumed.train(tmp_path / "b")
    assert resumed.step == 6 and steps_run == [3, 4, 5]  # resumed from the step-3 checkpoint
    for a, b in zip(full._trained(), resumed._trained(), strict=True):
        assert torch.equal(a, b)
    assert not torch.equal(resumed.album.params.rotation, torch.zeros_like(resumed.album.params.rotation))
    assert [r["loss"] for r in hist] == [r["loss"] for r in full.history]
    assert all(r["sds"] > 0 and r["photo"] > 0 and "geo" in r and "appearance" in r and "camera" in r for r in hist)
