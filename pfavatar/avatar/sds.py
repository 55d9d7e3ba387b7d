"""3D-consistent score distillation (paper eq. 3) as a function of a noise predictor.

The predictor is anything that maps (x_t, t, guidance scale) to a guided noise estimate
(`pfavatar.diffusion.guidance.GuidanceModel.predict_noise` does the classifier-free guidance):
the personalized UNet + ControlNet seeing the skeleton map of the canonical body from
the same camera (3D-SDS), the same without the skeleton (ablation "vanilla SDS"), or an oracle
that points at a ground-truth render (tests). Noising, the w(t) weighting, gradient clipping
and the non-finite guard live here, once, for all of them.

SDS is written as an MSE to a detached target (threestudio's form): d/dx 0.5*||x - (x - g)||^2 = g,
which is AMP-safe and lets the logged loss mean something (0.5 * ||g||^2 per sample).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Literal, Protocol

import torch

from pfavatar.avatar.schedules import Schedulable, ScheduleConfig, value_at
from pfavatar.config import Fraction, NonNegative


class NoisePredictor(Protocol):
    """(x_t (B,C,h,w), t (B,) long, guidance_scale) -> epsilon with classifier-free guidance applied."""

    def __call__(self, x_t: torch.Tensor, t: torch.Tensor, guidance_scale: float) -> torch.Tensor: ...


@dataclass(frozen=True)
class SDSConfig:
    """Score distillation settings."""

    guidance_scale: Schedulable[NonNegative] = 7.5  # classifier-free guidance scale (schedulable)
    t_min: Schedulable[Fraction] = 0.02  # lower end of the sampled timestep range, as a fraction of T (schedulable)
    t_max: Schedulable[Fraction] = ScheduleConfig("linear", ((0.0, 0.98), (0.6, 0.5)))  # upper end, annealed down over training (schedulable)
    weighting: Literal["sds", "uniform", "snr_sqrt"] = "sds"  # w(t): sds = 1 - abar_t (DreamFusion); uniform = 1; snr_sqrt = sqrt(abar_t (1 - abar_t))
    grad_clip: NonNegative = 0.0  # clip the SDS gradient's per-sample L2 norm to this (0 = off)
    grad_clip_value: NonNegative = 0.0  # clip each element of the SDS gradient to +-this (0 = off)
    skeleton: bool = True  # condition on the canonical body's skeleton map (false = ablation "vanilla SDS")


def timestep_range(cfg: SDSConfig, step: int, total: int, num_train_timesteps: int) -> tuple[int, int]:
    """Integer [lo, hi] timestep range at this step (annealed as configured)."""
    lo = value_at(cfg.t_min, step, total)
    hi = value_at(cfg.t_max, step, total)
    lo_i = max(1, int(round(lo * num_train_timesteps)))
    hi_i = min(num_train_timesteps - 1, max(lo_i, int(round(hi * num_train_timesteps))))
    return lo_i, hi_i


def weight(alphas_cumprod_t: torch.Tensor, kind: str) -> torch.Tensor:
    """w(t) for each sample, shaped (B,)."""
    if kind == "sds":
        return 1.0 - alphas_cumprod_t
    if kind == "uniform":
        return torch.ones_like(alphas_cumprod_t)
    if kind == "snr_sqrt":
        return torch.sqrt(alphas_cumprod_t * (1.0 - alphas_cumprod_t))
    raise ValueError(f"unknown SDS weighting {kind!r}")


@dataclass
class SDSResult:
    loss: torch.Tensor  # scalar, differentiable w.r.t. the latents (0 with a zero gradient when skipped)
    grad_norm: torch.Tensor  # mean per-sample L2 norm of the (clipped) SDS gradient (0-dim; nan when skipped)
    t: torch.Tensor  # the timesteps used
    skipped: torch.Tensor  # 0-dim bool: the gradient was non-finite and the term was dropped


def sds_loss(
    latents: torch.Tensor,
    predictor: NoisePredictor | Callable,
    alphas_cumprod: torch.Tensor,
    t: torch.Tensor,
    guidance_scale: float,
    weighting: str = "sds",
    grad_clip: float = 0.0,
    grad_clip_value: float = 0.0,
    generator: torch.Generator | None = None,
) -> SDSResult:
    """One SDS term on `latents` (B,C,h,w), differentiable back to whatever produced them.

    The non-finite guard is decided on the device (a dropped term has a zero target distance),
    so the term costs no host sync."""
    abar = alphas_cumprod.to(latents.device, torch.float32)[t].view(-1, 1, 1, 1)
    noise = torch.randn(latents.shape, generator=generator, dtype=torch.float32).to(latents.device)
    with torch.no_grad():
        x = latents.detach().float()
        x_t = abar.sqrt() * x + (1.0 - abar).sqrt() * noise
        eps = predictor(x_t.to(latents.dtype), t, guidance_scale).float()
        grad = weight(abar.view(-1), weighting).view(-1, 1, 1, 1) * (eps - noise)
        if grad_clip_value > 0:
            grad = grad.clamp(-grad_clip_value, grad_clip_value)
        norms = grad.flatten(1).norm(dim=1)
        if grad_clip > 0:
            grad = grad * (grad_clip / norms.clamp(min=grad_clip)).clamp(max=1.0).view(-1, 1, 1, 1)
            norms = grad.flatten(1).norm(dim=1)
        finite = torch.isfinite(grad).all()
        grad = torch.where(finite, grad, torch.zeros_like(grad))
    target = (x - grad).detach()
    loss = 0.5 * torch.nn.functional.mse_loss(latents.float(), target, reduction="sum") / latents.shape[0]
    grad_norm = torch.where(finite, norms.mean(), torch.full_like(norms.mean(), float("nan")))
    return SDSResult(loss=loss, grad_norm=grad_norm, t=t, skipped=~finite)
