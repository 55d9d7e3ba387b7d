"""Pixel-space stand-ins for the diffusion model, for tests of the SDS machinery without weights."""

from __future__ import annotations

import torch


def oracle_predictor(x_gt: torch.Tensor, alphas_cumprod: torch.Tensor):
    """A noise predictor whose x0 estimate is exactly `x_gt`: eps = (x_t - sqrt(abar) x_gt) / sqrt(1 - abar).
    Distilling with it must reproduce `x_gt`."""

    def predict(x_t: torch.Tensor, t: torch.Tensor, guidance_scale: float = 1.0):
        abar = alphas_cumprod.to(x_t.device, torch.float32)[t].view(-1, 1, 1, 1)
        return (x_t.float() - abar.sqrt() * x_gt.float()) / (1.0 - abar).sqrt()

    return predict


class PixelGuidance:
    """The part of GuidanceModel's interface the BoothAvatar trainer uses, in pixel space: images
    are their own latents, with SD's noise schedule."""

    device = torch.device("cpu")
    latent_scale = 1  # image pixels per latent pixel

    def __init__(self, alphas_cumprod: torch.Tensor):
        self.alphas_cumprod = alphas_cumprod
        self.num_train_timesteps = len(alphas_cumprod)

    def encode_images(self, images: torch.Tensor) -> torch.Tensor:
        return images * 2 - 1
