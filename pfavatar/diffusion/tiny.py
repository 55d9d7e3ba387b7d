"""The built-in `tiny` backend: random SD-1.5-shaped networks at diffusers' test sizes.

Built and loaded like every built-in backend (pfavatar.diffusion.builtin). Its CLIP
tokenizer is character-level: every byte, alone and word-final, plus the two special tokens
(514 tokens, no merges), with `model_max_length` 77 like SD's.
"""

from __future__ import annotations

from functools import partial

from pfavatar.diffusion.builtin import RandomBackend, wake_controlnet, write_clip_vocab

VERSION = "tiny-v2"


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
    wake_controlnet(controlnet, std=0.05)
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


TINY = RandomBackend(VERSION, partial(write_clip_vocab, vocab_size=514), _networks)
