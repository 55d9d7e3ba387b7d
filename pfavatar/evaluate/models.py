"""The `evaluate` stage's config and its learned metrics' networks, loaded from local folders.

CLIP (ViT-B/32: `openai/clip-vit-base-patch32`), DINO (ViT-S/16: `facebook/dino-vits16`) and
the LPIPS VGG backbone come from folders named in config (or a hub id, downloaded once when
online). A metric whose folder is not set, missing or unreadable is *unavailable*: it is
reported with the key to set, and its table cells read "n/a"; the run goes on.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from typing import Annotated
from pathlib import Path

import torch
from annotated_types import Ge, Gt

from pfavatar.config import Count, NonNegativeInt
from pfavatar.diffusion.backends import HUB_ID

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class EvaluateConfig:
    """Identity (CLIP-I/T, DINO) and image (PSNR/SSIM/LPIPS) metrics of the ControlBooth samples
    and the avatar's renders -> evaluate/<subject>/."""

    clip_path: str = ""  # CLIP ViT-B/32 (transformers folder or hub id); "" = CLIP-I/CLIP-T unavailable
    dino_path: str = ""  # DINO ViT-S/16 (transformers ViT folder or hub id); "" = DINO unavailable
    lpips_path: str = ""  # folder with VGG-16 weights (vgg16*.safetensors / torchvision vgg16-*.pth); "" = LPIPS unavailable
    samples_per_view: Count = 2  # stage-1 samples per novel-pose view of controlbooth.sample_views (own seeds)
    sample_seed: NonNegativeInt = 1000  # first seed of the stage-1 samples (not the sample grid's)
    prompt: str = "a photo of a {class_word}, {view}, full body"  # CLIP-T text of a full-body image
    head_prompt: str = "a close-up photo of the face of a {class_word}"  # CLIP-T text of a head crop
    head_scale: Annotated[float, Gt(1)] = 3.2  # head crop side / face extent (as crops.scale)
    head_min_face_px: Count = 6  # no head crop for a face smaller than this (pixels of the image it is cut from)
    head_size: Annotated[int, Ge(32)] = 224  # side the head crops are resized to


# metric family -> (config key, what it needs)
NEEDS = {
    "clip": ("evaluate.clip_path", "a CLIP ViT-B/32 folder (openai/clip-vit-base-patch32)"),
    "dino": ("evaluate.dino_path", "a DINO ViT-S/16 folder (facebook/dino-vits16)"),
    "lpips": ("evaluate.lpips_path", "a folder with VGG-16 weights (vgg16*.safetensors or torchvision's vgg16-*.pth)"),
}


def _source(value: str, root: Path | None) -> tuple[str, bool] | None:
    """(folder or hub id, local_files_only), or None when neither exists."""
    path = Path(value).expanduser()
    if not path.is_absolute() and root is not None:
        path = root / path
    if path.is_dir():
        return str(path.resolve()), True
    if HUB_ID.match(value):
        offline = os.environ.get("HF_HUB_OFFLINE", "").strip().lower() in ("1", "true", "yes", "on")
        return value, offline
    return None


@dataclass
class Networks:
    """The loaded networks (None = unavailable) and, per unavailable family, why."""

    clip: tuple | None = None  # (CLIPModel, tokenizer)
    dino: torch.nn.Module | None = None
    lpips: torch.nn.Module | None = None
    unavailable: dict[str, str] | None = None


def _load_clip(src: str, local: bool, device: torch.device):
    from transformers import CLIPModel, CLIPTokenizer

    model = CLIPModel.from_pretrained(src, local_files_only=local).to(device).eval()
    return model, CLIPTokenizer.from_pretrained(src, local_files_only=local)


def _load_dino(src: str, local: bool, device: torch.device):
    from transformers import ViTModel

    return ViTModel.from_pretrained(src, local_files_only=local, add_pooling_layer=False).to(device).eval()


def _load_lpips(src: str, local: bool, device: torch.device):
    from pfavatar.evaluate.metrics import load_lpips

    if not local:
        raise FileNotFoundError(f"{src}: LPIPS needs a local folder")
    return load_lpips(Path(src)).to(device)


def load_networks(cfg: EvaluateConfig, root: Path | None = None, families: tuple[str, ...] = ("clip", "dino", "lpips"),
                  device: torch.device | str = "cpu") -> Networks:
    """Every network whose config key is set and loads (on `device`); the others go to
    `unavailable` with the reason and the key to set."""
    out = Networks(unavailable={})
    loaders = {"clip": (cfg.clip_path, _load_clip), "dino": (cfg.dino_path, _load_dino), "lpips": (cfg.lpips_path, _load_lpips)}
    for family in families:
        value, loader = loaders[family]
        key, needs = NEEDS[family]
        if not value:
            out.unavailable[family] = f"{key} is not set: set it to {needs}"
            continue
        source = _source(value, root)
        if source is None:
            out.unavailable[family] = f"{key}: {value!r} is neither a folder nor a hub id: set it to {needs}"
            continue
        try:
            with torch.no_grad():
                setattr(out, family, loader(*source, device))
        except (OSError, ValueError, KeyError, RuntimeError) as exc:
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:300]
            out.unavailable[family] = f"{key}: cannot load {value!r} ({first}): set it to {needs}"
    for family, why in out.unavailable.items():
        log.warning("metric %s unavailable: %s", family, why)
    return out
