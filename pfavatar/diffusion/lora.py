"""LoRA adapters (peft) on the UNet and text encoder, saved in the interoperable diffusers format.

`save_lora` writes `pytorch_lora_weights.safetensors` through the pipeline's own
`save_lora_weights` (with the adapter configs as metadata), so any StableDiffusion(ControlNet)
Pipeline reads it with `load_lora_weights`, and so does `load_personalized` here.
"""

from __future__ import annotations

from pathlib import Path

import torch

LORA_FILE = "pytorch_lora_weights.safetensors"
UNET_TARGETS = ("to_k", "to_q", "to_v", "to_out.0")
TEXT_TARGETS = ("q_proj", "k_proj", "v_proj", "out_proj")


def add_lora(module: torch.nn.Module, targets: tuple[str, ...], rank: int, alpha: float, dropout: float) -> None:
    """Inject a trainable LoRA adapter; the base weights stay frozen."""
    from peft import LoraConfig

    module.add_adapter(
        LoraConfig(r=rank, lora_alpha=alpha, lora_dropout=dropout, init_lora_weights="gaussian", target_modules=list(targets))
    )


def lora_state(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    """The adapter weights in diffusers naming."""
    from diffusers.utils import convert_state_dict_to_diffusers
    from peft.utils import get_peft_model_state_dict

    return convert_state_dict_to_diffusers(get_peft_model_state_dict(module, save_embedding_layers=False))


def save_lora(folder: Path, unet: torch.nn.Module, text_encoder: torch.nn.Module | None) -> Path:
    from diffusers.loaders import StableDiffusionLoraLoaderMixin

    te = text_encoder if text_encoder is not None and getattr(text_encoder, "peft_config", None) else None
    StableDiffusionLoraLoaderMixin.save_lora_weights(
        str(folder),
        unet_lora_layers={k: v.detach().float().cpu().contiguous() for k, v in lora_state(unet).items()},
        text_encoder_lora_layers=(
            {k: v.detach().float().cpu().contiguous() for k, v in lora_state(te).items()} if te is not None else None
        ),
        weight_name=LORA_FILE,
        unet_lora_adapter_metadata=unet.peft_config["default"].to_dict(),
        text_encoder_lora_adapter_metadata=te.peft_config["default"].to_dict() if te is not None else None,
    )
    return Path(folder) / LORA_FILE
