import numpy as np
import pytest

from pfavatar.errors import ConfigError
from pfavatar.evaluate.metrics import evaluate_views, mask_iou, psnr, register_metric, ssim


def test_psnr_known_value():
    a = np.zeros((4, 4, 3))
    b = np.full((4, 4, 3), 0.1)
    assert psnr(a, b) == pytest.approx(20.0)
    assert psnr(a, a) == float("inf")


def test_ssim_identity_and_noise():
    rng = np.random.default_rng(0)
    img = rng.random((32, 32, 3))
    assert ssim(img, img) == pytest.approx(1.0)
    assert ssim(img, np.clip(img + rng.normal(0, 0.2, img.shape), 0, 1)) < 0.9


def test_mask_iou():
    a = np.zeros((4, 4)); a[:2] = 1
    b = np.zeros((4, 4)); b[:, :2] = 1
    assert mask_iou(a, b) == pytest.approx(4 / 12)


def test_evaluate_views_and_pluggable_metric():
    rgb = np.full((16, 16, 3), 0.5, np.float32)
    alpha = np.ones((16, 16), np.float32)
    out = evaluate_views([(rgb, alpha)], [(rgb, alpha)])
    assert out["mean"]["ssim"] == pytest.approx(1.0)
    with pytest.raises(ConfigError, match="lpips"):
        evaluate_views([(rgb, alpha)], [(rgb, alpha)], extra=("lpips",))
    register_metric("l1", lambda p, g: float(np.abs(p - g).mean()))
    assert evaluate_views([(rgb, alpha)], [(rgb * 0, alpha)], extra=("l1",))["mean"]["l1"] == pytest.approx(0.5)
