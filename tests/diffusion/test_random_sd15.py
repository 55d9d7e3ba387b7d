"""The random-sd15 backend has SD 1.5's sizes: parameter counts of the real networks, CLIP's
49408-token tokenizer with a 77-token context, built offline."""

import torch

from pfavatar.diffusion import random_sd15
from pfavatar.diffusion.backends import BUILTIN
from pfavatar.diffusion.builtin import write_clip_vocab


def test_networks_have_the_real_parameter_counts():
    # meta tensors: the shapes of the real networks without allocating (or initializing) 5.7 GB
    with torch.device("meta"):
        unet, controlnet, vae, text = random_sd15.networks()
    count = lambda m: sum(p.numel() for p in m.parameters())  # noqa: E731
    # stable-diffusion-v1-5 and control_v11p_sd15_openpose, counted from their published weights
    assert (count(unet), count(controlnet), count(vae), count(text)) == (859_520_964, 361_279_120, 83_653_863, 123_060_480)
    assert BUILTIN["random-sd15"] is random_sd15.RANDOM_SD15


def test_tokenizer_has_clips_vocabulary_size_and_context(tmp_path):
    from transformers import CLIPTokenizer

    write_clip_vocab(tmp_path, random_sd15.VOCAB_SIZE)
    tok = CLIPTokenizer.from_pretrained(tmp_path, model_max_length=77)
    assert len(tok) == 49408 and tok.model_max_length == 77
    assert (tok.bos_token_id, tok.eos_token_id) == (49406, 49407)  # CLIP's layout: the specials last
    ids = tok(["a photo of sks woman, front view"], padding="max_length", max_length=77).input_ids[0]
    assert len(ids) == 77 and max(ids) == 49407
    text = tok(["a photo of sks woman"]).input_ids[0]
    assert any(512 <= i < 49406 for i in text)  # merged tokens are used, not only single bytes
    assert tok.decode(text, skip_special_tokens=True).strip() == "a photo of sks woman"
