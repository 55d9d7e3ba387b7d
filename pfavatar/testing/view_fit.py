"""Fit a field straight to posed images with a photometric loss: the renderer's end-to-end check.

Random rays from all views per step, each step over a fresh random solid background (targets are
composited over the same colour through their masks, so the field must explain the silhouette),
Adam as in Instant-NGP, occupancy grid updates every `update_every` steps.
"""

from __future__ import annotations

import logging

import torch
from tqdm import tqdm

from pfavatar.evaluate.metrics import psnr
from pfavatar.nerf.config import NerfConfig
from pfavatar.nerf.field import make_optimizer
from pfavatar.nerf.render import background_color, render, render_rays

log = logging.getLogger(__name__)


def fit_views(field, occupancy, cameras, images: torch.Tensor, masks: torch.Tensor, cfg: NerfConfig | None = None,
              steps: int = 300, batch_rays: int = 4096, lr: float = 1e-2, seed: int = 0, progress: bool = False) -> list[float]:
    """Optimize `field` so its renders match `images` (V, H, W, 3) in [0, 1] under `masks` (V, H, W).

    Returns the per-step losses. Deterministic for a given seed on CPU.
    """
    cfg = cfg or NerfConfig()
    gen = torch.Generator().manual_seed(seed)  # CPU generator: same draws on any device
    dev = field.bbox_min.device
    origins, dirs = zip(*(c.rays() for c in cameras))
    origins, dirs = torch.stack(origins).reshape(-1, 3).to(dev), torch.stack(dirs).reshape(-1, 3).to(dev)
    rgb, alpha = images.reshape(-1, 3).float().to(dev), masks.reshape(-1, 1).float().to(dev)
    opt = make_optimizer(field, lr, lr)
    losses = []
    for step in tqdm(range(steps), disable=not progress, desc="fit nerf"):
        if occupancy is not None and step % cfg.occupancy.update_every == 0 and step > 0:
            occupancy.update(field, step=step, generator=gen)
        idx = torch.randint(0, origins.shape[0], (batch_rays,), generator=gen).to(dev)
        bg = background_color(cfg.render.train_background, gen).to(dev)
        target = rgb[idx] * alpha[idx] + bg * (1 - alpha[idx])
        out = render_rays(field, occupancy, origins[idx], dirs[idx], bg, cfg.render, generator=gen)
        loss = ((out["rgb"] - target) ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
        if step % 50 == 0:
            log.info("fit step %d loss %.5f samples/ray %.1f", step, losses[-1], out["samples_per_ray"])
    return losses


@torch.no_grad()
def view_psnrs(field, occupancy, cameras, images: torch.Tensor, masks: torch.Tensor, bg=(1.0, 1.0, 1.0), cfg: NerfConfig | None = None) -> list[float]:
    """PSNR of each camera's render against its image composited over `bg`."""
    cfg = cfg or NerfConfig()
    bg_t = torch.tensor(bg)
    out = []
    for cam, img, m in zip(cameras, images.cpu(), masks.cpu()):
        target = img * m[..., None] + bg_t * (1 - m[..., None])
        out.append(psnr(render(field, occupancy, cam, bg_t, cfg.render)["rgb"].cpu().numpy(), target.numpy()))
    return out
