"""Held-out photos are scored inside their person mask only."""

import math

import numpy as np
import pytest

from pfavatar.evaluate.holdout import masked_scores


def test_scores_count_only_the_person_mask():
    photo = np.random.default_rng(0).uniform(0.2, 0.8, (48, 32, 3)).astype(np.float32)
    mask = np.zeros((48, 32), bool)
    mask[10:40, 8:24] = True
    pred = np.where(mask[..., None], photo + 0.1, 1.0).astype(np.float32)  # 0.1 off on the person, anything off it
    opaque = np.ones((48, 32))
    s = masked_scores(pred, opaque, photo, mask)
    assert s["psnr"] == pytest.approx(20.0, abs=1e-3) and s["lpips"] is None
    assert s["coverage"] == 1.0 and s["psnr_covered"] == pytest.approx(s["psnr"])
    perfect = masked_scores(photo, opaque, photo, mask)
    assert perfect["psnr"] == float("inf") and perfect["ssim"] == pytest.approx(1.0) and s["ssim"] < 0.95


def test_a_render_that_misses_part_of_the_person_is_told_from_a_wrong_texture():
    """A render exact where it reaches, and white over the lower half of the person it misses
    (a photo fitted too small): the mask's PSNR falls, the covered part's does not."""
    photo = np.random.default_rng(1).uniform(0.2, 0.8, (48, 32, 3)).astype(np.float32)
    mask = np.zeros((48, 32), bool)
    mask[8:40, 8:24] = True
    opacity = np.zeros((48, 32))
    opacity[:24] = 1.0  # the render reaches the upper half of the person only
    pred = np.where(opacity[..., None] > 0.5, photo, 1.0).astype(np.float32)
    s = masked_scores(pred, opacity, photo, mask)
    assert s["coverage"] == pytest.approx(0.5) and s["psnr_covered"] == float("inf") and s["psnr"] < 10
    wrong = masked_scores(np.where(opacity[..., None] > 0.5, photo + 0.1, 1.0), opacity, photo, mask)
    assert wrong["psnr_covered"] == pytest.approx(20.0, abs=1e-3) and wrong["coverage"] == pytest.approx(0.5)
    nothing = masked_scores(pred, np.zeros((48, 32)), photo, mask)
    assert nothing["coverage"] == 0.0 and math.isnan(nothing["psnr_covered"])
