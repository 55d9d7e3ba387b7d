"""Image metrics of avatar renders against ground-truth views: PSNR, SSIM, LPIPS, mask IoU.

PSNR and SSIM are torchmetrics' (`data_range=1`, SSIM with an 11 px Gaussian window, sigma 1.5).
LPIPS is the VGG variant of Zhang et al. 2018 as in PuzzleAvatar's protocol: torchmetrics'
scaling and linear layers with its shipped linear weights (`lpips_models/vgg.pth`), over a
VGG-16 feature stack built here in torch from a local weight file, because torchmetrics and the
`lpips` package both take the backbone from torchvision (and its download cache), which cannot be
installed beside this torch build. Images are composited over white before any metric.

Three protocols on the 4 GT views (yaw 0/90/180/270; renders as premultiplied RGB + alpha, as
the NeRF renderer returns them, GT views as straight RGB + alpha):

- ``puzzle``: PuzzleAvatar's. The 4 views side by side in one image, both sides masked by the
  GT alpha (pixels outside the GT person white in both); PSNR, SSIM, LPIPS of that image.
- ``full``: per view, the whole image (the avatar's silhouette counts); mean over views.
- ``union``: per view, PSNR over the pixels inside the union of both masks, SSIM and LPIPS as the
  mean of their per-pixel maps over that union (a halo or a missing limb counts; the empty
  background does not inflate the score); mean over views.

Plus ``psnr_masked`` (PSNR over the GT person's pixels) and ``mask_iou``. LPIPS is None when no
network is given (the caller reports why: see `pfavatar.evaluate.models`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn
from torchmetrics.functional.image import peak_signal_noise_ratio, structural_similarity_index_measure

# VGG-16 `features` (torchvision layout: conv indices 0, 2, 5, 7, ...); LPIPS taps relu1_2 .. relu5_3.
_VGG16 = (64, 64, "M", 128, 128, "M", 256, 256, 256, "M", 512, 512, 512, "M", 512, 512, 512)
_TAPS = (4, 9, 16, 23, 30)  # end index (exclusive) of each LPIPS slice in `features`
_CHANNELS = (64, 128, 256, 512, 512)


def vgg16_features() -> nn.Sequential:
    layers: list[nn.Module] = []
    c_in = 3
    for v in _VGG16:
        if v == "M":
            layers.append(nn.MaxPool2d(2, 2))
        else:
            layers += [nn.Conv2d(c_in, v, 3, padding=1), nn.ReLU(inplace=False)]
            c_in = v
    return nn.Sequential(*layers)


class LpipsVgg(nn.Module):
    """LPIPS (VGG) distance; `forward(a, b)` on BCHW images in [0, 1] -> per-pixel map B1HW
    (its spatial mean is the LPIPS score)."""

    def __init__(self, features: nn.Sequential, lin_state: dict[str, torch.Tensor]):
        super().__init__()
        from torchmetrics.functional.image.lpips import NetLinLayer, ScalingLayer

        self.scaling = ScalingLayer()
        self.features = features
        self.lins = nn.ModuleList(NetLinLayer(c, use_dropout=True) for c in _CHANNELS)
        self.lins.load_state_dict({k.replace("lin", "", 1): v for k, v in lin_state.items()})
        self.eval().requires_grad_(False)

    def _taps(self, x: torch.Tensor) -> list[torch.Tensor]:
        out, start = [], 0
        for end in _TAPS:
            for layer in self.features[start:end]:
                x = layer(x)
            out.append(x / (x.pow(2).sum(1, keepdim=True).sqrt() + 1e-10))
            start = end
        return out

    @torch.no_grad()
    def forward(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        fa, fb = self._taps(self.scaling(2 * a - 1)), self._taps(self.scaling(2 * b - 1))
        size = a.shape[-2:]
        return sum(nn.functional.interpolate(lin((x - y) ** 2), size=size, mode="bilinear", align_corners=False)
                   for lin, x, y in zip(self.lins, fa, fb))


def load_lpips(folder: Path) -> LpipsVgg:
    """LPIPS from a local folder: the VGG-16 backbone as `vgg16.safetensors` or torchvision's
    `vgg16-*.pth` (keys `features.N.*`), and optionally the linear layers as `vgg.pth` (the lpips
    package's file; else torchmetrics' shipped copy)."""
    from safetensors.torch import load_file
    import torchmetrics

    folder = Path(folder)
    candidates = sorted(folder.glob("vgg16*.safetensors")) + sorted(folder.glob("vgg16*.pth"))
    if not candidates:
        raise FileNotFoundError(f"{folder}: no vgg16*.safetensors or vgg16*.pth backbone file")
    path = candidates[0]
    state = load_file(path) if path.suffix == ".safetensors" else torch.load(path, map_location="cpu", weights_only=True)
    features = vgg16_features()
    features.load_state_dict({k.removeprefix("features."): v for k, v in state.items() if k.startswith("features.")})
    lin_path = folder / "vgg.pth"
    if not lin_path.is_file():
        lin_path = Path(torchmetrics.__file__).parent / "functional" / "image" / "lpips_models" / "vgg.pth"
    return LpipsVgg(features, torch.load(lin_path, map_location="cpu", weights_only=True))


def _t(img: np.ndarray) -> torch.Tensor:
    """HWC [0,1] -> 1CHW float32."""
    return torch.from_numpy(np.ascontiguousarray(img, np.float32)).permute(2, 0, 1)[None]


def psnr(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray | None = None) -> float:
    """PSNR in dB for images in [0, 1]; over `mask` pixels (HxW bool) when given (nan if empty)."""
    p, g = torch.from_numpy(np.asarray(pred, np.float64)), torch.from_numpy(np.asarray(gt, np.float64))
    if mask is not None:
        m = torch.from_numpy(np.asarray(mask, bool))
        if not m.any():
            return float("nan")
        p, g = p[m], g[m]
    if torch.equal(p, g):
        return float("inf")
    return float(peak_signal_noise_ratio(p, g, data_range=1.0))


def ssim_map(pred: np.ndarray, gt: np.ndarray) -> tuple[float, np.ndarray]:
    """SSIM of two HxWx3 images in [0, 1] and its per-pixel map (HxW, channel mean)."""
    score, full = structural_similarity_index_measure(_t(pred), _t(gt), data_range=1.0,
                                                      return_full_image=True)
    return float(score), full[0].mean(0).numpy()


def ssim(pred: np.ndarray, gt: np.ndarray) -> float:
    return ssim_map(pred, gt)[0]


def lpips_map(net: LpipsVgg, pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    device = next(net.parameters()).device
    return net(_t(pred).to(device), _t(gt).to(device))[0, 0].cpu().numpy()


def mask_iou(pred: np.ndarray, gt: np.ndarray, threshold: float = 0.5) -> float:
    a, b = np.asarray(pred) > threshold, np.asarray(gt) > threshold
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 1.0


def composite(rgb: np.ndarray, alpha: np.ndarray, background: float = 1.0) -> np.ndarray:
    """RGB (straight, HxWx3) over a solid background using alpha (HxW)."""
    a = np.asarray(alpha, np.float32)[..., None]
    return np.asarray(rgb, np.float32) * a + background * (1 - a)


def over_white(premultiplied: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """A render's premultiplied RGB over white."""
    return np.clip(np.asarray(premultiplied, np.float32) + (1 - np.asarray(alpha, np.float32)[..., None]), 0, 1)


def _masked_mean(values: np.ndarray, mask: np.ndarray) -> float:
    return float(values[mask].mean()) if mask.any() else float("nan")


def puzzle_protocol(preds: list[np.ndarray], gts: list[tuple[np.ndarray, np.ndarray]], lpips: LpipsVgg | None) -> dict:
    """PuzzleAvatar's protocol on composited renders and (rgb, alpha) GT views: see the module doc."""
    pred = np.concatenate([composite(p, g_a) for p, (_, g_a) in zip(preds, gts, strict=True)], axis=1)
    gt = np.concatenate([composite(g_rgb, g_a) for g_rgb, g_a in gts], axis=1)
    return {"psnr": psnr(pred, gt), "ssim": ssim(pred, gt),
            "lpips": float(lpips_map(lpips, pred, gt).mean()) if lpips is not None else None}


def evaluate_views(
    preds: list[tuple[np.ndarray, np.ndarray]], gts: list[tuple[np.ndarray, np.ndarray]], lpips: LpipsVgg | None = None,
) -> dict:
    """Per-view and mean metrics (full-image and union-mask variants) of renders (premultiplied rgb
    HxWx3, alpha HxW) against GT views (straight rgb, alpha); `puzzle`: PuzzleAvatar's protocol."""
    views = []
    for (p_rgb, p_a), (g_rgb, g_a) in zip(preds, gts, strict=True):
        p, g = over_white(p_rgb, p_a), composite(g_rgb, g_a)
        gt_mask = np.asarray(g_a) > 0.5
        union = gt_mask | (np.asarray(p_a) > 0.5)
        s, s_map = ssim_map(p, g)
        l_map = lpips_map(lpips, p, g) if lpips is not None else None
        views.append({
            "psnr": psnr(p, g),
            "psnr_masked": psnr(p, g, mask=gt_mask),
            "psnr_union": psnr(p, g, mask=union),
            "ssim": s,
            "ssim_union": _masked_mean(s_map, union),
            "lpips": float(l_map.mean()) if l_map is not None else None,
            "lpips_union": _masked_mean(l_map, union) if l_map is not None else None,
            "mask_iou": mask_iou(p_a, g_a),
        })
    mean = {}
    for k in (views[0] if views else {}):
        values = [v[k] for v in views]
        mean[k] = None if any(v is None for v in values) else float(np.mean(values))
    puzzle = puzzle_protocol([over_white(r, a) for r, a in preds], gts, lpips) if views else {}
    return {"views": views, "mean": mean, "puzzle": puzzle}
