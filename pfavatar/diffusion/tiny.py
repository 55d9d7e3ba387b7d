"""The built-in `tiny` backend: random SD-1.5-shaped networks at diffusers' test sizes.

Written once with `save_pretrained` into `<cache>/tiny-v1/{base,controlnet}` and then loaded
back by `backends.load_components` exactly like a user's local diffusers folder. The CLIP
tokenizer is byte-level BPE over a vocabulary written here at run time (every byte, alone and
word-final, plus the two special tokens), with `model_max_length` 77 like SD's.
"""

from __future__ import annotations

import json
import logging
import tempfile
from pathlib import Path

import torch

from pfavatar.io.atomic import atomic_dir

log = logging.getLogger(__name__)

VERSION = "tiny-v2"
SEED = 0


def _bytes_to_unicode() -> list[str]:
    """GPT-2/CLIP byte-level alphabet: one printable character per byte value."""
    bs = list(range(ord("!"), ord("~") + 1)) + list(range(ord("¡"), ord("¬") + 1)) + list(range(ord("®"), ord("ÿ") + 1))
    cs = bs[:]
    n = 0
    for b in range(256):
        if b not in bs:
            bs.append(b)
            cs.append(256 + n)
            n += 1
    return [chr(c) for c in cs]


def write_vocab(folder: Path) -> None:
    """vocab.json + merges.txt of a character-level CLIP BPE (no merges needed)."""
    chars = _bytes_to_unicode()
    tokens = chars + [c + "</w>" for c in chars] + ["<|startoftext|>", "<|endoftext|>"]
    (folder / "vocab.json").write_text(json.dumps({t: i for i, t in enumerate(tokens)}))
    (folder / "merges.txt").write_text("#version: 0.2\n")


def _networks(vocab_size: int):
    from diffusers import AutoencoderKL, ControlNetModel, UNet2DConditionModel
    from transformers import CLIPTextConfig, CLIPTextModel

    common = dict(
        block_out_channels=(32, 64),
        layers_per_block=2,
        down_block_types=("DownBlock2D", "CrossAttnDownBlock2D"),
        cross_attention_dim=32,
        attention_head_dim=8,
        norm_num_groups=32,
    )
    unet = UNet2DConditionModel(
        sample_size=32, in_channels=4, out_channels=4, up_block_types=("CrossAttnUpBlock2D", "UpBlock2D"), **common
    )
    # Its conditioning embedding downsamples 2x, like the tiny VAE (SD's: 8x and 8x).
    controlnet = ControlNetModel(in_channels=4, conditioning_embedding_out_channels=(16, 32), **common)
    # A fresh ControlNet's output convolutions are zero (no effect until trained); give the
    # random one non-zero ones so pose conditioning really changes the tiny model's output.
    for conv in [*controlnet.controlnet_down_blocks, controlnet.controlnet_mid_block, controlnet.controlnet_cond_embedding.conv_out]:
        torch.nn.init.normal_(conv.weight, std=0.05)
    vae = AutoencoderKL(
        block_out_channels=(32, 64),
        in_channels=3,
        out_channels=3,
        down_block_types=("DownEncoderBlock2D", "DownEncoderBlock2D"),
        up_block_types=("UpDecoderBlock2D", "UpDecoderBlock2D"),
        latent_channels=4,
        norm_num_groups=32,
        sample_size=64,
    )
    text_encoder = CLIPTextModel(
        CLIPTextConfig(
            bos_token_id=vocab_size - 2,
            eos_token_id=vocab_size - 1,
            pad_token_id=vocab_size - 1,
            hidden_size=32,
            intermediate_size=37,
            layer_norm_eps=1e-05,
            num_attention_heads=4,
            num_hidden_layers=5,
            vocab_size=vocab_size,
            max_position_embeddings=77,
        )
    )
    return unet, controlnet, vae, text_encoder


def build_tiny(cache: Path) -> tuple[Path, Path]:
    """Build (once) and return the tiny base-model folder and ControlNet folder."""
    root = Path(cache) / VERSION
    base, controlnet_dir = root / "base", root / "controlnet"
    if (base / "model_index.json").exists() and (controlnet_dir / "config.json").exists():
        return base, controlnet_dir
    from diffusers import PNDMScheduler, StableDiffusionPipeline
    from transformers import CLIPTokenizer

    log.info("building the tiny diffusion backend in %s", root)
    with atomic_dir(root) as tmp, tempfile.TemporaryDirectory() as vocab_dir:
        write_vocab(Path(vocab_dir))
        tokenizer = CLIPTokenizer.from_pretrained(vocab_dir, model_max_length=77)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(SEED)
            unet, controlnet, vae, text_encoder = _networks(len(tokenizer))
        # SD 1.5's scheduler config (scaled-linear betas, 1000 steps, epsilon prediction).
        scheduler = PNDMScheduler(
            beta_start=0.00085, beta_end=0.012, beta_schedule="scaled_linear", num_train_timesteps=1000,
            skip_prk_steps=True, steps_offset=1, set_alpha_to_one=False,
        )
        pipe = StableDiffusionPipeline(
            vae=vae, text_encoder=text_encoder, tokenizer=tokenizer, unet=unet, scheduler=scheduler,
            safety_checker=None, feature_extractor=None, requires_safety_checker=False,
        )
        pipe.save_pretrained(tmp / "base")
        controlnet.save_pretrained(tmp / "controlnet")
    return base, controlnet_dir
