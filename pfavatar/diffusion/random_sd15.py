"""The built-in `random-sd15` backend: the real SD 1.5 and OpenPose ControlNet architectures
with random weights.

The configs below are those of `stable-diffusion-v1-5/stable-diffusion-v1-5` (unet/, vae/,
text_encoder/ config.json) and `lllyasviel/control_v11p_sd15_openpose`, written in code: the
compute, memory and every shape are the real model's, only the weights are random (and so the
images are noise). Built once into the cache and loaded through the local-folder path
(pfavatar.diffusion.builtin); about 5.7 GB of fp32 safetensors. The tokenizer has CLIP's 49408
tokens and 77-token context, with synthetic merges (see `builtin.write_clip_vocab`).
"""

from __future__ import annotations

from functools import partial

from pfavatar.diffusion.builtin import RandomBackend, wake_controlnet, write_clip_vocab

VERSION = "random-sd15-v1"
VOCAB_SIZE = 49408

BLOCKS = dict(
    down_block_types=("CrossAttnDownBlock2D", "CrossAttnDownBlock2D", "CrossAttnDownBlock2D", "DownBlock2D"),
    block_out_channels=(320, 640, 1280, 1280),
    layers_per_block=2,
    attention_head_dim=8,
    cross_attention_dim=768,
    norm_num_groups=32,
    norm_eps=1e-5,
    act_fn="silu",
    downsample_padding=1,
    flip_sin_to_cos=True,
    freq_shift=0,
)
UNET = dict(
    sample_size=64, in_channels=4, out_channels=4, center_input_sample=False, mid_block_scale_factor=1,
    up_block_types=("UpBlock2D", "CrossAttnUpBlock2D", "CrossAttnUpBlock2D", "CrossAttnUpBlock2D"), **BLOCKS,
)
CONTROLNET = dict(
    in_channels=4, conditioning_embedding_out_channels=(16, 32, 96, 256), controlnet_conditioning_channel_order="rgb",
    **BLOCKS,
)
VAE = dict(
    in_channels=3, out_channels=3, latent_channels=4, layers_per_block=2, sample_size=512, norm_num_groups=32,
    block_out_channels=(128, 256, 512, 512), act_fn="silu", scaling_factor=0.18215,
    down_block_types=("DownEncoderBlock2D",) * 4, up_block_types=("UpDecoderBlock2D",) * 4,
)
# SD 1.5's text_encoder/config.json, including its bos/eos/pad ids (0/2/1, not the tokenizer's).
TEXT = dict(
    vocab_size=VOCAB_SIZE, hidden_size=768, intermediate_size=3072, num_hidden_layers=12, num_attention_heads=12,
    max_position_embeddings=77, hidden_act="quick_gelu", projection_dim=768, layer_norm_eps=1e-5,
    bos_token_id=0, eos_token_id=2, pad_token_id=1,
)


def networks(vocab_size: int = VOCAB_SIZE):
    """(unet, controlnet, vae, text_encoder) at SD 1.5 size, randomly initialized (seed outside)."""
    from diffusers import AutoencoderKL, ControlNetModel, UNet2DConditionModel
    from transformers import CLIPTextConfig, CLIPTextModel

    if vocab_size != VOCAB_SIZE:
        raise ValueError(f"random-sd15: the tokenizer has {vocab_size} tokens, SD 1.5's text encoder {VOCAB_SIZE}")
    unet = UNet2DConditionModel(**UNET)
    controlnet = ControlNetModel(**CONTROLNET)
    wake_controlnet(controlnet, std=0.01)
    return unet, controlnet, AutoencoderKL(**VAE), CLIPTextModel(CLIPTextConfig(**TEXT))


RANDOM_SD15 = RandomBackend(VERSION, partial(write_clip_vocab, vocab_size=VOCAB_SIZE), networks)
