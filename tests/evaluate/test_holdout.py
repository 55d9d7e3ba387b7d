"""Held-out photos are scored inside their person mask only."""

import numpy as np
import pytest

from pfavatar.evaluate.holdout import masked_scores


def test_scores_count_only_the_person_mask():
    photo = np.random.default_rng(0).uniform(0.2, 0.8, (48, 32, 3)).astype(np.float32)
    mask = np.zeros((48, 32), bool)
    mask[10:40, 8:24] = True
    pred = np.where(mask[..., None], photo + 0.1, 1.0).astype(np.float32)  # 0.1 off on the person, anything off it
    s = masked_scores(pred, photo, mask)
    assert s["psnr"] == pytest.approx(20.0, abs=1e-3) and s["lpips"] is None
    perfect = masked_scores(photo, photo, mask)
    assert perfect["psnr"] == float("inf") and perfect["ssim"] == pytest.approx(1.0) and s["ssim"] < 0.95
