"""The ControlBooth loss (paper equations 1-2): one step's batch of album and prior samples, and
its per-sample noise-prediction losses split into L_rec (the album half) and L_cppl (the prior
half), each Min-SNR weighted on its OWN timesteps (diffusers' scripts weight the concatenated
batch)."""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class Batch:
    """One step's samples: the first `n_instance` rows are album tuples, the rest priors."""

    latents: torch.Tensor
    input_ids: torch.Tensor
    controls: torch.Tensor | None
    masks: torch.Tensor | None
    noise: torch.Tensor
    timesteps: torch.Tensor
    n_instance: int
    instance_idx: list[int]
    prior_idx: list[int]


def snr_weights(noise_scheduler, timesteps: torch.Tensor, gamma: float) -> torch.Tensor:
    """Min-SNR loss weights for these timesteps (ones when gamma is 0)."""
    if gamma <= 0:
        return torch.ones(timesteps.shape, dtype=torch.float32, device=timesteps.device)
    from diffusers.training_utils import compute_snr

    snr = compute_snr(noise_scheduler, timesteps)
    w = torch.clamp(snr, max=gamma) / snr
    if noise_scheduler.config.prediction_type == "v_prediction":
        w = torch.clamp(snr, max=gamma) / (snr + 1)
    return w


def split_loss(per_sample: torch.Tensor, timesteps: torch.Tensor, n_instance: int, noise_scheduler, gamma: float):
    """(L_rec, L_cppl) from per-sample losses, each half weighted on its own timesteps."""
    inst, prior = per_sample[:n_instance], per_sample[n_instance:]
    rec = (snr_weights(noise_scheduler, timesteps[:n_instance], gamma) * inst).mean()
    if prior.numel() == 0:
        return rec, torch.zeros((), device=per_sample.device)
    cppl = (snr_weights(noise_scheduler, timesteps[n_instance:], gamma) * prior).mean()
    return rec, cppl
