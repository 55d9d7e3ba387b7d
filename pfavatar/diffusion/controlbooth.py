"""ControlBooth training (paper equations 1-2): L = L_rec + lambda_cppl * L_cppl.

Every step draws `batch_size` album tuples and as many prior tuples into ONE batch: noised
cached VAE latents, the (trainable) text encoder's embedding of each caption, and the frozen
ControlNet's residuals from each skeleton map fed into the UNet. The per-sample noise-
prediction losses are split into the instance and prior halves, each weighted on its OWN
timesteps (Min-SNR, optional; diffusers' scripts weight the concatenated batch, #5791).
UNet and text encoder train as LoRA (default) or fully; trainable parameters stay fp32 under
bf16/fp16 autocast. Checkpoints hold trainable weights, optimizer and RNG state, so a killed
run resumes to the same result.
"""

from __future__ import annotations

import json
import logging
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import torch
from annotated_types import Ge, Interval
from safetensors.torch import load_file, save_file
from tqdm import tqdm

from pfavatar.config import config_hash, Count, Fraction, NonNegative, NonNegativeInt, Positive, to_dict
from pfavatar.diffusion import lora
from pfavatar.diffusion.backends import (
    Components, DiffusionConfig, autocast, autocast_dtype, cast_frozen, check_resolution, device_of, load_components,
)
from pfavatar.diffusion.cppl import Batch, split_loss
from pfavatar.diffusion.data import TupleSet
from pfavatar.diffusion.skeletons import GRID_VIEWS
from pfavatar.io.atomic import atomic_dir, write_json
from pfavatar.io.train_state import optimizer_tensors, restore_optimizer

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ControlBoothConfig:
    """Stage-1 personalization of the pose-aware diffusion model."""

    max_steps: Count = 500  # optimizer steps (each: batch_size album + batch_size prior samples)
    batch_size: Count = 1  # album samples per step; the same number of prior samples joins them
    resolution: Annotated[int, Ge(16)] = 512  # square training resolution
    finetune: Literal["lora", "full"] = "lora"  # LoRA adapters (default) or a full fine-tune
    lora_rank: Count = 16  # LoRA rank of UNet and text-encoder attention projections
    lora_alpha: Positive = 16.0  # LoRA alpha (scale = alpha / rank)
    lora_dropout: Annotated[float, Interval(ge=0, lt=1)] = 0.0  # LoRA dropout
    learning_rate: Positive = 1e-4  # UNet learning rate (use ~2e-6 for finetune: full)
    train_text_encoder: bool = True  # also adapt the text encoder
    text_encoder_lr: Positive = 5e-5  # text-encoder learning rate
    lr_warmup_steps: NonNegativeInt = 0  # linear warm-up, then constant
    weight_decay: NonNegative = 1e-2  # AdamW weight decay
    max_grad_norm: NonNegative = 1.0  # gradient clipping (0 = off)
    lambda_cppl: NonNegative = 1.0  # weight of the Condition Prior Preservation Loss (0 = L_rec only)
    snr_gamma: NonNegative = 0.0  # Min-SNR weighting gamma on each half's own timesteps (0 = off)
    masked_loss: bool = False  # restrict L_rec to the person mask
    background: Literal["white", "keep"] = "white"  # album photos: person on white (as the paper) or as shot
    crop_margin: Fraction = 0.1  # margin around the person bbox of each square crop, per side
    use_head_data: bool = True  # head crops as extra instance data (ablation: false)
    pose_conditioning: bool = True  # false = vanilla DreamBooth ablation: no ControlNet, class-prompt priors
    gradient_checkpointing: bool = False  # trade compute for memory
    checkpoint_every: NonNegativeInt = 100  # save a resumable checkpoint every N steps (0 = never)
    checkpoints_keep: Count = 2  # how many checkpoints to keep
    seed: NonNegativeInt = 0  # seed of LoRA init, batch draws, noise and timesteps
    sample_views: tuple[str, ...] = ("front", "side", "back", "apose")  # novel poses of the sample grid
    sample_prompt: str = "a photo of {token} {class_word}, {view}, full body"  # sample grid prompt
    sample_steps: Count = 30  # sampler steps of the sample grid
    sample_sampler: Literal["euler_ancestral", "ddpm", "ddim", "dpmpp_2m"] = "dpmpp_2m"  # sample grid sampler
    sample_guidance: NonNegative = 7.5  # sample grid guidance scale
    sample_seed: NonNegativeInt = 1  # sample grid seed (the same for personalized and base model)

    def __post_init__(self):
        unknown = sorted(set(self.sample_views) - set(GRID_VIEWS))
        if unknown:
            raise ValueError(f"sample_views: unknown view {unknown[0]!r}; known: {sorted(GRID_VIEWS)}")


# Fields that do not change the trained weights: a checkpoint is resumable across them.
_NOT_TRAINING = {"max_steps", "checkpoint_every", "checkpoints_keep"} | {
    f for f in ControlBoothConfig.__dataclass_fields__ if f.startswith("sample_")
}


class ControlBooth:
    """Holds the networks, cached latents and optimizer; `train` runs (or resumes) the loop."""

    def __init__(
        self, cfg: ControlBoothConfig, backend: DiffusionConfig, album: TupleSet, priors: TupleSet | None,
        comps: Components | None = None, root: Path | None = None,
    ):
        if cfg.lambda_cppl > 0 and priors is None:
            raise ValueError("lambda_cppl > 0 needs a prior set")
        self.cfg, self.backend = cfg, backend
        self.device = device_of(backend)
        self.dtype = autocast_dtype(backend, self.device)
        self.comps = comps or load_components(backend, pose_conditioning=cfg.pose_conditioning, root=root)
        if not cfg.pose_conditioning:
            self.comps.controlnet = None
        check_resolution(cfg.resolution, self.comps, "controlbooth.resolution")
        self.album, self.priors = album, priors if cfg.lambda_cppl > 0 else None
        torch.manual_seed(cfg.seed)  # LoRA init draws from the global generator
        self._setup_trainable()
        cast_frozen(self.comps, self.device, self.dtype)
        self.album_latents = self._encode(album)
        self.prior_latents = self._encode(self.priors) if self.priors is not None else None
        self.album_ids = self._tokenize(album.captions)
        self.prior_ids = self._tokenize(self.priors.captions) if self.priors is not None else None
        self.generator = torch.Generator("cpu").manual_seed(cfg.seed)
        self.scaler = torch.amp.GradScaler(self.device.type, enabled=self.dtype == torch.float16)
        self.step = 0
        self.history: list[dict] = []

    # ---- setup -------------------------------------------------------------------------
    def _setup_trainable(self) -> None:
        cfg, c = self.cfg, self.comps
        if cfg.finetune == "lora":
            lora.add_lora(c.unet, lora.UNET_TARGETS, cfg.lora_rank, cfg.lora_alpha, cfg.lora_dropout)
            if cfg.train_text_encoder:
                lora.add_lora(c.text_encoder, lora.TEXT_TARGETS, cfg.lora_rank, cfg.lora_alpha, cfg.lora_dropout)
        else:
            c.unet.requires_grad_(True)
            c.text_encoder.requires_grad_(cfg.train_text_encoder)
        if cfg.gradient_checkpointing:
            c.unet.enable_gradient_checkpointing()
            if cfg.train_text_encoder:
                c.text_encoder.activation_checkpointing_enable(activation_checkpointing_kwargs={"use_reentrant": False})
        c.unet.train()
        c.text_encoder.train(cfg.train_text_encoder)
        groups = [{"params": self._params("unet"), "lr": cfg.learning_rate}]
        if cfg.train_text_encoder:
            groups.append({"params": self._params("text_encoder"), "lr": cfg.text_encoder_lr})
        for g in groups:
            g["base_lr"] = g["lr"]
        self.optimizer = torch.optim.AdamW(groups, weight_decay=cfg.weight_decay)

    def _params(self, which: str) -> list[torch.nn.Parameter]:
        return [p for p in getattr(self.comps, which).parameters() if p.requires_grad]

    def trainable_state(self) -> dict[str, torch.Tensor]:
        """Every trainable tensor by qualified name (the checkpointed weights)."""
        out = {}
        for which in ("unet", "text_encoder"):
            for name, p in getattr(self.comps, which).named_parameters():
                if p.requires_grad:
                    out[f"{which}.{name}"] = p.detach()
        return out

    @torch.no_grad()
    def _encode(self, data: TupleSet) -> dict[str, torch.Tensor]:
        """VAE posterior (mean, std) of fixed training images, cached once; sampled every step."""
        vae = self.comps.vae
        means, stds = [], []
        for i in range(0, len(data), 8):
            x = data.images[i : i + 8].to(self.device)
            with autocast(self.device, self.dtype):
                dist = vae.encode(x).latent_dist
            means.append(dist.mean.float().cpu())
            stds.append(dist.std.float().cpu())
        return {"mean": torch.cat(means), "std": torch.cat(stds)}

    def _tokenize(self, captions: list[str]) -> torch.Tensor:
        tok = self.comps.tokenizer
        return tok(captions, padding="max_length", max_length=tok.model_max_length, truncation=True, return_tensors="pt").input_ids

    # ---- one step ----------------------------------------------------------------------
    def sample_batch(self) -> Batch:
        """Draw album and prior rows (generator-driven: reproducible and resumable)."""
        g, n = self.generator, self.cfg.batch_size
        inst = torch.randint(len(self.album), (n,), generator=g).tolist()
        prior = torch.randint(len(self.priors), (n,), generator=g).tolist() if self.priors is not None else []
        mean = self.album_latents["mean"][inst]
        std = self.album_latents["std"][inst]
        ids, controls, masks = self.album_ids[inst], self.album.controls[inst], self.album.masks[inst]
        if prior:
            mean = torch.cat([mean, self.prior_latents["mean"][prior]])
            std = torch.cat([std, self.prior_latents["std"][prior]])
            ids = torch.cat([ids, self.prior_ids[prior]])
            controls = torch.cat([controls, self.priors.controls[prior]])
            masks = torch.cat([masks, torch.ones_like(self.priors.masks[prior])])
        vae_cfg = self.comps.vae.config
        latents = mean + std * torch.randn(mean.shape, generator=g)
        latents = (latents - (getattr(vae_cfg, "shift_factor", None) or 0.0)) * vae_cfg.scaling_factor
        noise = torch.randn(latents.shape, generator=g)
        t = torch.randint(0, self.comps.noise_scheduler.config.num_train_timesteps, (len(latents),), generator=g)
        lat_masks = None
        if self.cfg.masked_loss:
            lat_masks = torch.nn.functional.interpolate(masks, size=latents.shape[-2:], mode="area")
        return Batch(
            latents=latents, input_ids=ids, controls=controls if self.comps.controlnet is not None else None,
            masks=lat_masks, noise=noise, timesteps=t, n_instance=n, instance_idx=inst, prior_idx=prior,
        )

    def predict(self, noisy: torch.Tensor, t: torch.Tensor, emb: torch.Tensor, controls: torch.Tensor | None) -> torch.Tensor:
        """UNet noise prediction, with the frozen ControlNet's residuals when pose-conditioned."""
        c = self.comps
        kw = {}
        if c.controlnet is not None and controls is not None:
            down, mid = c.controlnet(noisy, t, encoder_hidden_states=emb, controlnet_cond=controls, return_dict=False)
            kw = dict(down_block_additional_residuals=down, mid_block_additional_residual=mid)
        return c.unet(noisy, t, encoder_hidden_states=emb, **kw).sample

    def losses(self, batch: Batch) -> dict[str, torch.Tensor]:
        c, dev = self.comps, self.device
        latents, noise, t = batch.latents.to(dev), batch.noise.to(dev), batch.timesteps.to(dev)
        noisy = c.noise_scheduler.add_noise(latents, noise, t)
        if c.noise_scheduler.config.prediction_type == "v_prediction":
            target = c.noise_scheduler.get_velocity(latents, noise, t)
        else:
            target = noise
        controls = batch.controls.to(dev) if batch.controls is not None else None
        with autocast(dev, self.dtype):
            emb = c.text_encoder(batch.input_ids.to(dev))[0]
            pred = self.predict(noisy, t, emb, controls)
        se = (pred.float() - target.float()) ** 2
        if batch.masks is not None:
            m = batch.masks.to(dev)
            per = (se * m).sum(dim=(1, 2, 3)) / (m.sum(dim=(1, 2, 3)) * se.shape[1]).clamp(min=1.0)
        else:
            per = se.mean(dim=(1, 2, 3))
        rec, cppl = split_loss(per, t, batch.n_instance, c.noise_scheduler, self.cfg.snr_gamma)
        return {"loss": rec + self.cfg.lambda_cppl * cppl, "rec": rec, "cppl": cppl}

    def train_step(self) -> dict[str, float]:
        cfg = self.cfg
        scale = min(1.0, (self.step + 1) / cfg.lr_warmup_steps) if cfg.lr_warmup_steps > 0 else 1.0
        for g in self.optimizer.param_groups:
            g["lr"] = g["base_lr"] * scale
        terms = self.losses(self.sample_batch())
        self.optimizer.zero_grad(set_to_none=True)
        self.scaler.scale(terms["loss"]).backward()
        params = [p for g in self.optimizer.param_groups for p in g["params"]]
        if cfg.max_grad_norm > 0:
            self.scaler.unscale_(self.optimizer)
            torch.nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)
        self.scaler.step(self.optimizer)
        self.scaler.update()
        self.step += 1
        row = {"step": self.step, **{k: float(v.detach()) for k, v in terms.items()}, "lr": self.optimizer.param_groups[0]["lr"]}
        self.history.append(row)
        return row

    # ---- loop, checkpoints -----------------------------------------------------------
    def resume_key(self) -> str:
        """What a checkpoint must match to be resumed: training config, models, data."""
        train_cfg = {k: v for k, v in to_dict(self.cfg).items() if k not in _NOT_TRAINING}
        data = {
            "album": [self.album.ids, self.album.captions, float(self.album.images.sum())],
            "priors": [self.priors.ids, float(self.priors.images.sum())] if self.priors is not None else None,
        }
        return config_hash({"cfg": train_cfg, "models": self.comps.sources, "data": data})

    def train(self, work_dir: Path | None = None, stop_after: int | None = None) -> list[dict]:
        """Train to `max_steps`, resuming from the newest matching checkpoint in `work_dir`.

        `stop_after` ends the run early after that many steps in total (to test resumption).
        """
        cfg = self.cfg
        if work_dir is not None:
            self.load_latest(Path(work_dir))
        end = cfg.max_steps if stop_after is None else min(cfg.max_steps, stop_after)
        bar = tqdm(total=end, initial=self.step, desc="controlbooth", unit="step")
        while self.step < end:
            row = self.train_step()
            bar.update(1)
            bar.set_postfix(loss=f"{row['loss']:.4f}")
            if self.step % 25 == 0 or self.step == end:
                log.info("step %d loss %.5f rec %.5f cppl %.5f", self.step, row["loss"], row["rec"], row["cppl"])
            if work_dir is not None and cfg.checkpoint_every > 0 and self.step % cfg.checkpoint_every == 0 and self.step < cfg.max_steps:
                self.save_checkpoint(Path(work_dir))  # never at the end: a finished run leaves nothing to resume
        bar.close()
        return self.history

    def save_checkpoint(self, work_dir: Path) -> Path:
        target = work_dir / f"checkpoint-{self.step:07d}"
        with atomic_dir(target) as tmp:
            save_file({k: v.float().cpu().contiguous() for k, v in self.trainable_state().items()}, tmp / "trainable.safetensors")
            opt_tensors, opt_meta = optimizer_tensors(self.optimizer)
            save_file(opt_tensors, tmp / "optimizer.safetensors")
            rng = {"generator": self.generator.get_state(), "torch": torch.get_rng_state()}
            if torch.cuda.is_available():
                rng["cuda"] = torch.cuda.get_rng_state()
            save_file(rng, tmp / "rng.safetensors")
            write_json(tmp / "state.json", {"step": self.step, "resume_key": self.resume_key(), "history": self.history,
                                            "optimizer": opt_meta, "scaler": self.scaler.state_dict()})
        for old in sorted(work_dir.glob("checkpoint-*"))[: -self.cfg.checkpoints_keep or None]:
            shutil.rmtree(old, ignore_errors=True)
        log.info("checkpoint %s", target)
        return target

    def load_latest(self, work_dir: Path) -> bool:
        key = self.resume_key()
        for ckpt in sorted(work_dir.glob("checkpoint-*"), reverse=True):
            try:
                state = json.loads((ckpt / "state.json").read_text())
            except (OSError, ValueError):
                continue
            if state.get("resume_key") != key or state["step"] > self.cfg.max_steps:
                log.info("ignoring %s (made with another config, models or data)", ckpt)
                continue
            self.load_checkpoint(ckpt, state)
            log.info("resumed from %s at step %d", ckpt, self.step)
            return True
        return False

    def load_checkpoint(self, ckpt: Path, state: dict) -> None:
        weights = load_file(ckpt / "trainable.safetensors")
        live = self.trainable_state()
        if set(weights) != set(live):
            raise ValueError(f"{ckpt}: trainable parameters do not match this model")
        with torch.no_grad():
            for k, p in live.items():
                p.copy_(weights[k].to(p.device, p.dtype))
        restore_optimizer(self.optimizer, load_file(ckpt / "optimizer.safetensors", device=str(self.device)), state["optimizer"])
        self.scaler.load_state_dict(state["scaler"])
        rng = load_file(ckpt / "rng.safetensors")
        self.generator.set_state(rng["generator"])
        torch.set_rng_state(rng["torch"])
        if "cuda" in rng and torch.cuda.is_available():
            torch.cuda.set_rng_state(rng["cuda"])
        self.step = int(state["step"])
        self.history = list(state["history"])

    # ---- outputs -----------------------------------------------------------------------
    def save_weights(self, folder: Path) -> list[str]:
        """LoRA: `pytorch_lora_weights.safetensors` (diffusers format). Full: unet/ and text_encoder/."""
        c = self.comps
        if self.cfg.finetune == "lora":
            lora.save_lora(folder, c.unet, c.text_encoder if self.cfg.train_text_encoder else None)
            return [lora.LORA_FILE]
        c.unet.save_pretrained(folder / "unet")
        written = ["unet"]
        if self.cfg.train_text_encoder:
            c.text_encoder.save_pretrained(folder / "text_encoder")
            written.append("text_encoder")
        return written
