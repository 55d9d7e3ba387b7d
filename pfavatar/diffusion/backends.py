"""Diffusion backends: the base model (UNet, VAE, text encoder, tokenizer, scheduler) and the
OpenPose ControlNet, from a hub id, a local diffusers folder, or a built-in random backend
(`tiny`: test sizes; `random-sd15`: the real SD 1.5 architectures).

Every source goes through one loading path (`from_pretrained` on a folder or hub id), so the
random models the demo and the tests use exercise exactly the code a user's SD 1.5 folder takes.
Loading is offline (`local_files_only`) when the source is a local folder or an already cached
hub id; an uncached hub id gets one short connection check first (`hub.py`), so an offline
machine stops in seconds. A missing or incomplete model is a PfavatarError naming the key.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Literal

import torch

from pfavatar.device import check_spec, resolve_device
from pfavatar.diffusion import builtin, random_sd15, tiny
from pfavatar.errors import ConfigError, PfavatarError

log = logging.getLogger(__name__)

HUB_ID = re.compile(r"^[A-Za-z0-9][\w.-]*/[\w.-]+$")
# Config value -> built-in random backend (built once under `builtin_cache`).
BUILTIN: dict[str, builtin.RandomBackend] = {"tiny": tiny.TINY, "random-sd15": random_sd15.RANDOM_SD15}


@dataclass(frozen=True)
class DiffusionConfig:
    """Which diffusion weights to use and on what device; shared by priors, ControlBooth and SDS."""

    base_model: str = "stable-diffusion-v1-5/stable-diffusion-v1-5"  # hub id, local diffusers folder, "tiny" or "random-sd15"
    controlnet: str = "lllyasviel/control_v11p_sd15_openpose"  # hub id, local diffusers folder, "tiny" or "random-sd15"
    revision: str = ""  # hub revision of both models ("" = default branch)
    variant: str = ""  # weight file variant, e.g. "fp16" ("" = the full-precision files)
    device: str = "auto"  # the device of every torch stage: "auto" (cuda when available, else cpu), "cpu", "cuda" or "cuda:N"
    mixed_precision: Literal["auto", "no", "bf16", "fp16"] = "auto"  # "auto": bf16 on CUDA, fp32 on CPU
    builtin_cache: str = "cache/diffusion"  # where the built-in random backends are built, relative to results/

    def __post_init__(self):
        check_spec(self.device)


@dataclass
class Components:
    """The loaded networks; `controlnet` is None when pose conditioning is off."""

    unet: torch.nn.Module
    vae: torch.nn.Module
    text_encoder: torch.nn.Module
    tokenizer: object
    noise_scheduler: object  # DDPMScheduler with the base model's training noise schedule
    controlnet: torch.nn.Module | None = None
    sources: dict = field(default_factory=dict)


def device_of(cfg: DiffusionConfig) -> torch.device:
    return resolve_device(cfg.device)


def autocast_dtype(cfg: DiffusionConfig, device: torch.device) -> torch.dtype | None:
    """The autocast dtype (None = plain fp32). Trainable parameters always stay fp32."""
    mp = cfg.mixed_precision
    if mp == "auto":
        mp = "bf16" if device.type == "cuda" else "no"
    return {"no": None, "bf16": torch.bfloat16, "fp16": torch.float16}[mp]


def autocast(device: torch.device, dtype: torch.dtype | None):
    if dtype is None:
        return contextlib.nullcontext()
    return torch.autocast(device_type=device.type, dtype=dtype)


def resolve_source(value: str, key: str, cfg: DiffusionConfig, root: Path | None = None) -> tuple[str, bool]:
    """Config value -> (path or hub id, local_files_only). Builds a built-in backend on demand."""
    if value in BUILTIN:
        base, controlnet = builtin.build(BUILTIN[value], Path(cfg.builtin_cache))
        return str(base if key == "diffusion.base_model" else controlnet), True
    path = Path(value).expanduser()
    if not path.is_absolute() and root is not None and (root / path).exists():
        path = root / path
    if path.is_dir():
        return str(path.resolve()), True
    if HUB_ID.match(value) and not path.exists():
        from pfavatar.diffusion.hub import check_hub_source

        offline = os.environ.get("HF_HUB_OFFLINE", "").strip().lower() in ("1", "true", "yes", "on")
        return value, check_hub_source(value, key, cfg.revision, offline)
    raise ConfigError(
        f"{key}: model folder {value!r} not found. Set {key} to a local diffusers folder "
        f"(with model_index.json / config.json), a hub id, or \"tiny\" / \"random-sd15\" for a built-in random model"
    )


def _load(cls, source: str, local: bool, key: str, cfg: DiffusionConfig, subfolder: str | None = None, **kw):
    """`cls.from_pretrained` with errors turned into one message naming the config key."""
    kwargs = dict(local_files_only=local, **kw)
    if subfolder:
        kwargs["subfolder"] = subfolder
    if cfg.revision and not local:
        kwargs["revision"] = cfg.revision
    if cfg.variant:
        kwargs["variant"] = cfg.variant
    try:
        return cls.from_pretrained(source, **kwargs)
    except (OSError, ValueError, EnvironmentError) as exc:
        where = f"{source}/{subfolder}" if subfolder else source
        hint = (
            "the hub is unreachable or HF_HUB_OFFLINE is set and the weights are not cached"
            if not Path(source).is_dir()
            else "the folder is not a complete diffusers model"
        )
        first = str(exc).strip().splitlines()[0][:300] if str(exc).strip() else type(exc).__name__
        raise PfavatarError(
            f"{key}: cannot load {cls.__name__} from {where!r} ({hint}: {first}). "
            f"Set {key} to a local diffusers folder or a cached hub id (or \"tiny\" / \"random-sd15\")"
        ) from None


def load_components(cfg: DiffusionConfig, pose_conditioning: bool = True, root: Path | None = None) -> Components:
    """Load the base model parts and (if `pose_conditioning`) the ControlNet, in fp32 on CPU."""
    from diffusers import AutoencoderKL, ControlNetModel, DDPMScheduler, UNet2DConditionModel
    from transformers import CLIPTextModel, CLIPTokenizer

    key = "diffusion.base_model"
    src, local = resolve_source(cfg.base_model, key, cfg, root)
    log.info("loading base model %s (local_files_only=%s)", src, local)
    with _quiet_transformers():
        tokenizer = _load(CLIPTokenizer, src, local, key, cfg, "tokenizer")
        text_encoder = _load(CLIPTextModel, src, local, key, cfg, "text_encoder")
    vae = _load(AutoencoderKL, src, local, key, cfg, "vae")
    unet = _load(UNet2DConditionModel, src, local, key, cfg, "unet")
    noise_scheduler = _load(DDPMScheduler, src, local, key, cfg, "scheduler")
    controlnet = None
    sources = {"base_model": src}
    if pose_conditioning:
        ckey = "diffusion.controlnet"
        csrc, clocal = resolve_source(cfg.controlnet, ckey, cfg, root)
        log.info("loading ControlNet %s (local_files_only=%s)", csrc, clocal)
        controlnet = _load(ControlNetModel, csrc, clocal, ckey, cfg)
        sources["controlnet"] = csrc
    for m in (unet, vae, text_encoder, controlnet):
        if m is not None:
            m.requires_grad_(False).eval()
    return Components(unet, vae, text_encoder, tokenizer, noise_scheduler, controlnet, sources)


@contextlib.contextmanager
def _quiet_transformers() -> Iterator[None]:
    from transformers.utils import logging as tlog

    level = tlog.get_verbosity()
    tlog.set_verbosity_error()
    try:
        yield
    finally:
        tlog.set_verbosity(level)


def vae_scale_factor(vae) -> int:
    return 2 ** (len(vae.config.block_out_channels) - 1)


def check_resolution(resolution: int, comps: Components, key: str) -> None:
    """The resolution must survive the VAE and every UNet downsampling exactly."""
    mult = vae_scale_factor(comps.vae) * 2 ** (len(comps.unet.config.block_out_channels) - 1)
    if resolution % mult:
        raise ConfigError(f"{key}: {resolution} is not a multiple of {mult} (VAE and UNet downsampling)")


def make_sampler(name: str, scheduler_config):
    """An inference scheduler built from the base model's scheduler config."""
    from diffusers import DDIMScheduler, DDPMScheduler, DPMSolverMultistepScheduler, EulerAncestralDiscreteScheduler

    classes = {
        "euler_ancestral": EulerAncestralDiscreteScheduler,
        "ddpm": DDPMScheduler,
        "ddim": DDIMScheduler,
        "dpmpp_2m": DPMSolverMultistepScheduler,
    }
    return classes[name].from_config(scheduler_config)


def make_pipeline(comps: Components, sampler: str = "euler_ancestral"):
    """A StableDiffusion(ControlNet)Pipeline around already loaded components (no copy)."""
    from diffusers import StableDiffusionControlNetPipeline, StableDiffusionPipeline

    kw = dict(
        vae=comps.vae,
        text_encoder=comps.text_encoder,
        tokenizer=comps.tokenizer,
        unet=comps.unet,
        scheduler=make_sampler(sampler, comps.noise_scheduler.config),
        safety_checker=None,
        feature_extractor=None,
        requires_safety_checker=False,
    )
    if comps.controlnet is not None:
        pipe = StableDiffusionControlNetPipeline(controlnet=comps.controlnet, **kw)
    else:
        pipe = StableDiffusionPipeline(**kw)
    pipe.set_progress_bar_config(disable=True)
    return pipe


def cast_frozen(comps: Components, device: torch.device, dtype: torch.dtype | None) -> None:
    """Move every network to `device`; frozen weights go to the autocast dtype to save memory."""
    for m in (comps.unet, comps.vae, comps.text_encoder, comps.controlnet):
        if m is None:
            continue
        m.to(device)
        if dtype is not None:
            for p in m.parameters():
                if not p.requires_grad:
                    p.data = p.data.to(dtype)
