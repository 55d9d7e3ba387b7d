import numpy as np
import pytest

from pfavatar.evaluate.metrics import evaluate_views, mask_iou, psnr, ssim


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


def test_evaluate_views_protocols():
    rgb = np.full((16, 16, 3), 0.5, np.float32)
    alpha = np.ones((16, 16), np.float32)
    out = evaluate_views([(rgb, alpha)], [(rgb, alpha)])
    assert out["mean"]["psnr"] == float("inf") and out["mean"]["mask_iou"] == 1.0
    assert out["mean"]["lpips"] is None and out["puzzle"]["lpips"] is None  # no network given
    half = alpha.copy(); half[:, 8:] = 0  # the GT person: the left half
    halo = half.copy(); halo[:, 8:10] = 1  # the render: the same plus a 2 px halo
    out = evaluate_views([(rgb * halo[..., None], halo)], [(rgb, half)])
    assert out["mean"]["mask_iou"] == pytest.approx(0.8)
    assert out["mean"]["psnr_masked"] == float("inf")  # right inside the GT person
    assert out["mean"]["psnr_union"] < out["mean"]["psnr"]  # the halo weighs more inside the union
    assert out["mean"]["ssim_union"] < 1.0 and out["mean"]["ssim"] < 1.0
    assert out["puzzle"]["psnr"] == float("inf")  # masked by the GT alpha: the halo is cut away
