"""Image metrics for avatar renders against ground-truth views (PuzzleIOI protocol).

PSNR, SSIM and mask IoU are computed here. Learned metrics (LPIPS, CLIP-I/T, DINO) need
pretrained weights this project cannot download: they plug in through `register_metric`
(a name and a function `(pred HWC, gt HWC) -> float`, loaded from a user-given local path),
and `evaluate_views` computes every registered metric it is asked for, failing with a clear
message for one that is not registered.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from skimage.metrics import structural_similarity

from pfavatar.errors import ConfigError

MetricFn = Callable[[np.ndarray, np.ndarray], float]
_REGISTRY: dict[str, MetricFn] = {}

# Learned metrics the paper reports, with what a user must provide to enable them.
LEARNED = {
    "lpips": "an LPIPS network (e.g. the `lpips` package with local VGG/Alex weights)",
    "clip_i": "a local CLIP image encoder (e.g. openai/clip-vit-base-patch32 folder)",
    "clip_t": "a local CLIP text+image encoder",
    "dino": "a local DINO ViT (e.g. facebook/dino-vits16 folder)",
}


def psnr(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray | None = None) -> float:
    """PSNR in dB for images in [0, 1]; over `mask` pixels (HxW bool) when given."""
    diff = (np.asarray(pred, np.float64) - np.asarray(gt, np.float64)) ** 2
    if mask is not None:
        m = np.asarray(mask, bool)
        if not m.any():
            return float("nan")
        diff = diff[m]
    mse = float(np.mean(diff))
    return float("inf") if mse == 0 else float(10 * np.log10(1.0 / mse))


def ssim(pred: np.ndarray, gt: np.ndarray) -> float:
    """SSIM of two HxWx3 images in [0, 1] (Gaussian window, as in Wang et al. 2004)."""
    return float(
        structural_similarity(
            np.asarray(pred, np.float64), np.asarray(gt, np.float64), channel_axis=-1, data_range=1.0,
            gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
        )
    )


def mask_iou(pred: np.ndarray, gt: np.ndarray, threshold: float = 0.5) -> float:
    a, b = np.asarray(pred) > threshold, np.asarray(gt) > threshold
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 1.0


def register_metric(name: str, fn: MetricFn) -> None:
    """Add a learned metric (LPIPS, CLIP, DINO...) built by the caller from local weights."""
    _REGISTRY[name] = fn


def composite(rgb: np.ndarray, alpha: np.ndarray, background: float = 1.0) -> np.ndarray:
    """RGB (premultiplied or not, HxWx3) over a solid background using alpha (HxW)."""
    a = np.asarray(alpha, np.float32)[..., None]
    return np.asarray(rgb, np.float32) * a + background * (1 - a)


def evaluate_views(
    preds: list[tuple[np.ndarray, np.ndarray]],
    gts: list[tuple[np.ndarray, np.ndarray]],
    extra: tuple[str, ...] = (),
) -> dict:
    """Per-view and mean metrics for (rgb HxWx3, alpha HxW) pairs, both straight (not premultiplied).

    Both sides are composited over the same white background, so the metric sees the
    silhouette as well as the colours; masked PSNR over the GT person isolates appearance, and
    PSNR over the union of both masks counts a halo or a missing limb as well.
    """
    for name in extra:
        if name not in _REGISTRY:
            hint = LEARNED.get(name, "a function registered with pfavatar.evaluate.metrics.register_metric")
            raise ConfigError(f"metric {name!r} is not available: it needs {hint}; register it or remove it from the metrics list")
    views = []
    for (p_rgb, p_a), (g_rgb, g_a) in zip(preds, gts, strict=True):
        p, g = composite(p_rgb, p_a), composite(g_rgb, g_a)
        row = {
            "psnr": psnr(p, g),
            "psnr_masked": psnr(p, g, mask=np.asarray(g_a) > 0.5),
            "psnr_union": psnr(p, g, mask=(np.asarray(g_a) > 0.5) | (np.asarray(p_a) > 0.5)),
            "ssim": ssim(p, g),
            "mask_iou": mask_iou(p_a, g_a),
        }
        for name in extra:
            row[name] = float(_REGISTRY[name](p, g))
        views.append(row)
    mean = {k: float(np.mean([v[k] for v in views])) for k in views[0]} if views else {}
    return {"views": views, "mean": mean}
