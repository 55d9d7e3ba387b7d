"""The personalized pose-aware model as a noise predictor: what BoothAvatar's 3D-SDS calls.

`GuidanceModel.load(backend, "results/controlbooth/<subject>")` loads the base model, the
ControlNet and ControlBooth's personalization (LoRA file or fully fine-tuned folders) through
the same path as the sample grid, and offers prompt encoding, differentiable VAE encoding and
`predict_noise(latents, t, cond, uncond, control, guidance_scale)` with classifier-free
guidance, always returning epsilon (v-prediction models are converted).
"""

from __future__ import annotations

import logging
from pathlib import Path

import torch

from pfavatar.diffusion.backends import (
    Components, DiffusionConfig, autocast, autocast_dtype, cast_frozen, device_of, load_components, make_pipeline,
    vae_scale_factor,
)
from pfavatar.diffusion.lora import LORA_FILE
from pfavatar.errors import InputError

log = logging.getLogger(__name__)


def apply_personalization(comps: Components, folder: Path) -> str:
    """Load ControlBooth's output into `comps` in place; returns "lora" or "full"."""
    folder = Path(folder)
    if (folder / LORA_FILE).exists():
        make_pipeline(comps).load_lora_weights(str(folder), weight_name=LORA_FILE)
        return "lora"
    if (folder / "unet").is_dir():
        from diffusers import UNet2DConditionModel
        from transformers import CLIPTextModel

        comps.unet = UNet2DConditionModel.from_pretrained(folder / "unet", local_files_only=True).requires_grad_(False).eval()
        if (folder / "text_encoder").is_dir():
            comps.text_encoder = CLIPTextModel.from_pretrained(folder / "text_encoder", local_files_only=True).requires_grad_(False).eval()
        return "full"
    raise InputError(f"{folder}: no {LORA_FILE} and no unet/ folder: not a ControlBooth output")


class GuidanceModel:
    """Frozen (personalized) UNet + ControlNet + VAE + text encoder on one device."""

    def __init__(self, comps: Components, device: torch.device, dtype: torch.dtype | None):
        self.comps, self.device, self.dtype = comps, device, dtype
        cast_frozen(comps, device, dtype)
        for m in (comps.unet, comps.vae, comps.text_encoder, comps.controlnet):
            if m is not None:
                m.requires_grad_(False).eval()
        self.scheduler = comps.noise_scheduler
        self.alphas_cumprod = self.scheduler.alphas_cumprod.to(device)
        self.latent_scale = vae_scale_factor(comps.vae)  # image pixels per latent pixel

    @classmethod
    def load(
        cls, backend: DiffusionConfig, personalization: str | Path | None = None, pose_conditioning: bool = True,
        root: Path | None = None,
    ) -> "GuidanceModel":
        comps = load_components(backend, pose_conditioning=pose_conditioning, root=root)
        if personalization is not None:
            kind = apply_personalization(comps, Path(personalization))
            log.info("personalization %s (%s)", personalization, kind)
        device = device_of(backend)
        return cls(comps, device, autocast_dtype(backend, device))

    @property
    def num_train_timesteps(self) -> int:
        return self.scheduler.config.num_train_timesteps

    @torch.no_grad()
    def encode_prompts(self, prompts: list[str]) -> torch.Tensor:
        tok = self.comps.tokenizer
        ids = tok(prompts, padding="max_length", max_length=tok.model_max_length, truncation=True, return_tensors="pt").input_ids
        with autocast(self.device, self.dtype):
            return self.comps.text_encoder(ids.to(self.device))[0]

    def encode_images(self, images: torch.Tensor, sample: bool = False, generator: torch.Generator | None = None) -> torch.Tensor:
        """Images in [0, 1] (B, 3, H, W) -> scaled latents; differentiable w.r.t. `images`."""
        vae = self.comps.vae
        with autocast(self.device, self.dtype):
            dist = vae.encode(images.to(self.device) * 2.0 - 1.0).latent_dist
        z = dist.sample(generator) if sample else dist.mean
        return z.float() * vae.config.scaling_factor

    def add_noise(self, latents: torch.Tensor, noise: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        return self.scheduler.add_noise(latents, noise, t)

    @torch.no_grad()
    def predict_noise(
        self, latents: torch.Tensor, t: torch.Tensor, cond: torch.Tensor, uncond: torch.Tensor | None = None,
        control: torch.Tensor | None = None, guidance_scale: float = 7.5, control_scale: float = 1.0,
    ) -> torch.Tensor:
        """Epsilon with classifier-free guidance. `control`: skeleton maps in [0, 1] (B, 3, H, W)
        at latent size x `latent_scale`; None (or a model without ControlNet) = no pose."""
        b = latents.shape[0]
        t = t.to(self.device).expand(b) if t.ndim == 0 or t.numel() == 1 else t.to(self.device)
        x, tt, emb, ctrl = latents.to(self.device), t, cond.to(self.device), control
        use_cfg = uncond is not None and guidance_scale != 1.0
        if use_cfg:
            x, tt = torch.cat([x, x]), torch.cat([t, t])
            emb = torch.cat([uncond.to(self.device).expand_as(cond), emb])
            ctrl = torch.cat([control, control]) if control is not None else None
        c = self.comps
        kw = {}
        with autocast(self.device, self.dtype):
            if c.controlnet is not None and ctrl is not None:
                down, mid = c.controlnet(
                    x, tt, encoder_hidden_states=emb, controlnet_cond=ctrl.to(self.device), conditioning_scale=control_scale,
                    return_dict=False,
                )
                kw = dict(down_block_additional_residuals=down, mid_block_additional_residual=mid)
            out = c.unet(x, tt, encoder_hidden_states=emb, **kw).sample.float()
        if self.scheduler.config.prediction_type == "v_prediction":
            a = self.alphas_cumprod[tt].view(-1, 1, 1, 1)
            out = a.sqrt() * out + (1 - a).sqrt() * x.float()
        if use_cfg:
            eps_u, eps_c = out.chunk(2)
            return eps_u + guidance_scale * (eps_c - eps_u)
        return out
