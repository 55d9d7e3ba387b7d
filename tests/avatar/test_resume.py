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
