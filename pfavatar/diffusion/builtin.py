"""How the built-in random backends are built: diffusers folders written once, loaded like a user's.

Each is a base-model folder (UNet, VAE, CLIP text encoder + tokenizer, SD 1.5's scheduler) and
an OpenPose-style ControlNet folder, built from configs in code with seeded random weights,
saved with `save_pretrained` into `<cache>/<version>/{base,controlnet}` and then loaded back by
`backends.load_components` exactly like a local SD 1.5 folder: the loading path is exercised,
only the weights are random. The tokenizer is built offline from a vocabulary written here. The
backends themselves (`tiny`, `random-sd15`) are their own modules; `backends.BUILTIN` names them.
"""

from __future__ import annotations

import itertools
import json
import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import torch

from pfavatar.io.atomic import atomic_dir

log = logging.getLogger(__name__)

SEED = 0


@dataclass(frozen=True)
class RandomBackend:
    """How one built-in backend is made: its cache folder name, vocabulary and networks."""

    version: str  # folder under the cache; bump it when the networks change
    write_vocab: Callable[[Path], None]  # writes vocab.json + merges.txt of the CLIP tokenizer
    networks: Callable[[int], tuple]  # vocab size -> (unet, controlnet, vae, text_encoder)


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


def write_clip_vocab(folder: Path, vocab_size: int) -> None:
    """vocab.json + merges.txt of a byte-level CLIP BPE with `vocab_size` tokens, laid out like
    CLIP's: the 256 bytes, the same word-final ("</w>"), the merges, then <|startoftext|> and
    <|endoftext|> last. The merges are synthetic (character pairs, lowercase letters first), not
    CLIP's learned ones: ids and lengths behave like the real tokenizer's, the split differs."""
    chars = _bytes_to_unicode()
    n_merges = vocab_size - 2 * len(chars) - 2
    if n_merges < 0:
        raise ValueError(f"vocab_size {vocab_size} is below the {2 * len(chars) + 2} byte and special tokens")
    first = sorted(chars, key=lambda c: (not c.isascii() or not c.isalpha(), not c.islower(), c))
    pairs = itertools.islice(((a, b) for a in first for b in [*first, *(c + "</w>" for c in first)]), n_merges)
    merges = [f"{a} {b}" for a, b in pairs]
    tokens = chars + [c + "</w>" for c in chars] + [m.replace(" ", "") for m in merges] + ["<|startoftext|>", "<|endoftext|>"]
    (folder / "vocab.json").write_text(json.dumps({t: i for i, t in enumerate(tokens)}))
    (folder / "merges.txt").write_text("\n".join(["#version: 0.2", *merges]) + "\n")


def wake_controlnet(controlnet: torch.nn.Module, std: float) -> None:
    """A fresh ControlNet's output convolutions are zero (no effect until trained); give the
    random one non-zero ones so pose conditioning really changes the model's output."""
    convs = [*controlnet.controlnet_down_blocks, controlnet.controlnet_mid_block, controlnet.controlnet_cond_embedding.conv_out]
    for conv in convs:
        torch.nn.init.normal_(conv.weight, std=std)


def sd15_scheduler():
    """SD 1.5's scheduler config (scaled-linear betas, 1000 steps, epsilon prediction)."""
    from diffusers import PNDMScheduler

    return PNDMScheduler(
        beta_start=0.00085, beta_end=0.012, beta_schedule="scaled_linear", num_train_timesteps=1000,
        skip_prk_steps=True, steps_offset=1, set_alpha_to_one=False,
    )


def build(spec: RandomBackend, cache: Path) -> tuple[Path, Path]:
    """Build (once) and return the base-model folder and the ControlNet folder of `spec`."""
    root = Path(cache) / spec.version
    base, controlnet_dir = root / "base", root / "controlnet"
    if (base / "model_index.json").exists() and (controlnet_dir / "config.json").exists():
        return base, controlnet_dir
    from diffusers import StableDiffusionPipeline
    from transformers import CLIPTokenizer

    log.info("building the %s diffusion backend in %s", spec.version, root)
    with atomic_dir(root) as tmp, tempfile.TemporaryDirectory() as vocab_dir:
        spec.write_vocab(Path(vocab_dir))
        tokenizer = CLIPTokenizer.from_pretrained(vocab_dir, model_max_length=77)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(SEED)
            unet, controlnet, vae, text_encoder = spec.networks(len(tokenizer))
        pipe = StableDiffusionPipeline(
            vae=vae, text_encoder=text_encoder, tokenizer=tokenizer, unet=unet, scheduler=sd15_scheduler(),
            safety_checker=None, feature_extractor=None, requires_safety_checker=False,
        )
        pipe.save_pretrained(tmp / "base")
        controlnet.save_pretrained(tmp / "controlnet")
    return base, controlnet_dir

