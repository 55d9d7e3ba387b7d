"""Prior data for the Condition Prior Preservation Loss (CPPL, paper equation 2).

The frozen base model + ControlNet, sampled with an ancestral sampler from random noise, draw a
generic member of the class ("a photo of a woman, side view, full body") in random body poses
and viewpoints given as skeleton maps: by default the body model's (`priors.poses: body`, the
`prior_poses` rule's `prior_poses/<num_images>_<resolution>_<seed>/`, whose sidecars give the
view phrase), else a user's folder of skeleton PNGs. A prior set depends only on the class word
and these settings (and the body settings that shape the skeletons), never on a subject, so it
is cached as `priors/<class>_<hash>/` and shared by every subject with the same class and
settings; retraining a subject never regenerates it.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import cv2
import numpy as np
import torch
from annotated_types import Ge
from tqdm import tqdm

from pfavatar.body.config import BodyConfig
from pfavatar.config import config_hash, Count, NonNegative, NonNegativeInt, to_dict
from pfavatar.diffusion.skeletons import folder_skeletons
from pfavatar.diffusion.backends import (
    DiffusionConfig, autocast, autocast_dtype, cast_frozen, device_of, load_components, make_pipeline,
)
from pfavatar.errors import InputError
from pfavatar.io.atomic import write_json

log = logging.getLogger(__name__)
BODY_POSES = "body"  # priors.poses value: the body model's prior_poses rule output


@dataclass(frozen=True)
class PriorsConfig:
    """How the CPPL prior images are generated (shared across subjects of a class)."""

    num_images: Count = 200  # prior images per class word and setting
    resolution: Annotated[int, Ge(16)] = 512  # square image size (the training resolution)
    steps: Count = 30  # sampler steps per image
    sampler: Literal["euler_ancestral", "ddpm"] = "euler_ancestral"  # an ancestral sampler, as in the paper
    guidance_scale: NonNegative = 7.5  # classifier-free guidance scale
    controlnet_scale: NonNegative = 1.0  # ControlNet residual scale
    prompts: tuple[str, ...] = (
        "a photo of a {class_word}, {view}, full body",
        "a full body photo of a {class_word}, {view}, plain background",
    )  # class prompt templates, cycled; {view} becomes "front view" / "side view" / "back view"
    negative_prompt: str = "lowres, blurry, bad anatomy, cropped, extra limbs"  # for guidance
    poses: str = "body"  # "body": the body model's random-pose skeleton maps (rule prior_poses, `body` settings); else a folder of skeleton PNGs (relative to results/)
    batch_size: Count = 4  # images per sampler call
    seed: NonNegativeInt = 0  # seed of poses, noise and sampling

    def __post_init__(self):
        if self.poses == BODY_POSES and not 64 <= self.resolution <= 2048:  # what rule prior_poses draws
            raise ValueError(f"resolution: the body model's skeleton maps need 64..2048 px, got {self.resolution}")
        if not self.poses:
            raise ValueError('poses: "body" or a folder of skeleton PNGs')


def slug(word: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", word.lower()).strip("-") or "class"


def prior_set_name(
    cfg: PriorsConfig, backend: DiffusionConfig, class_word: str, pose_conditioning: bool, body: BodyConfig = BodyConfig(),
) -> str:
    """`<class>_<hash>`: the hash covers exactly what changes the images. `body` is the body
    config the `prior_poses` rule draws with (the global `body` section); it counts only when
    the skeletons are the body model's."""
    key = {
        "priors": to_dict(cfg),
        "base_model": backend.base_model,
        "controlnet": backend.controlnet if pose_conditioning else None,
        "revision": backend.revision,
        "variant": backend.variant,
        "class_word": class_word,
        "pose_conditioning": pose_conditioning,
    }
    if cfg.poses == BODY_POSES:
        key["body"] = to_dict(body)
    return f"{slug(class_word)}_{config_hash(key)[:10]}"


def body_poses_folder(cfg: PriorsConfig) -> str:
    """The `prior_poses` rule output (relative to results/) that `poses: body` reads."""
    return f"prior_poses/{cfg.num_images}_{cfg.resolution}_{cfg.seed}"


def prompt_for(template: str, class_word: str, view: str) -> str:
    """Fill a template; an unknown view drops its phrase cleanly."""
    text = template.format(class_word=class_word, view=f"{view} view" if view else "")
    return re.sub(r"\s*,\s*(,\s*)+", ", ", text).strip(" ,")


def generate_priors(
    cfg: PriorsConfig, backend: DiffusionConfig, class_word: str, pose_conditioning: bool, out: Path,
    root: Path | None = None, poses_dir: Path | None = None,
) -> list[dict]:
    """Write `out/images/*.png`, `out/poses/*.png`, `out/index.json` and a contact sheet.
    `poses_dir`: the skeleton-map folder (default `cfg.poses`; `poses: body` needs the body
    model's `prior_poses/...` folder here, which the workflow's rule prior_poses writes)."""
    if poses_dir is None:
        if cfg.poses == BODY_POSES:
            raise InputError(f"priors.poses = body: give the body model's skeleton-map folder "
                             f"({body_poses_folder(cfg)}, rule prior_poses)")
        poses_dir = Path(cfg.poses)
    found = folder_skeletons(Path(poses_dir), cfg.resolution)
    if len(found) < cfg.num_images:
        log.warning("%s: %d skeleton maps for %d prior images: reusing them", poses_dir, len(found), cfg.num_images)
    poses = [found[i % len(found)] for i in range(cfg.num_images)]
    comps = load_components(backend, pose_conditioning=pose_conditioning, root=root)
    device = device_of(backend)
    dtype = autocast_dtype(backend, device)
    cast_frozen(comps, device, dtype)
    pipe = make_pipeline(comps, cfg.sampler)
    (out / "images").mkdir(parents=True, exist_ok=True)
    (out / "poses").mkdir(parents=True, exist_ok=True)
    items = []
    for start in tqdm(range(0, cfg.num_images, cfg.batch_size), desc="priors", unit="batch"):
        idx = list(range(start, min(start + cfg.batch_size, cfg.num_images)))
        prompts = [prompt_for(cfg.prompts[i % len(cfg.prompts)], class_word, poses[i][1]) for i in idx]
        gens = [torch.Generator("cpu").manual_seed(cfg.seed * 1_000_003 + i) for i in idx]
        kw = dict(
            prompt=prompts, negative_prompt=[cfg.negative_prompt] * len(idx), height=cfg.resolution,
            width=cfg.resolution, num_inference_steps=cfg.steps, guidance_scale=cfg.guidance_scale,
            generator=gens, output_type="np",
        )
        if pose_conditioning:
            control = torch.from_numpy(np.stack([poses[i][0] for i in idx])).permute(0, 3, 1, 2).float() / 255.0
            kw.update(image=control, controlnet_conditioning_scale=cfg.controlnet_scale)
        with torch.no_grad(), autocast(device, dtype):
            images = pipe(**kw).images
        for j, i in enumerate(idx):
            name = f"{i:05d}.png"
            _write_rgb(out / "images" / name, images[j])
            _write_rgb(out / "poses" / name, poses[i][0].astype(np.float32) / 255.0)
            items.append({"id": f"prior_{i:05d}", "image": f"images/{name}", "pose_map": f"poses/{name}",
                          "prompt": prompts[j], "view": poses[i][1], "seed": cfg.seed * 1_000_003 + i})
    write_json(out / "index.json", {"class_word": class_word, "pose_conditioning": pose_conditioning, "items": items})
    _contact_sheet(out, items[:16])
    return items


def _write_rgb(path: Path, img: np.ndarray) -> None:
    u8 = (np.clip(img, 0.0, 1.0) * 255).round().astype(np.uint8)
    if not cv2.imwrite(str(path), cv2.cvtColor(u8, cv2.COLOR_RGB2BGR)):
        raise OSError(f"{path}: could not write image")


def _contact_sheet(out: Path, items: list[dict]) -> None:
    """Pairs (skeleton | image) of the first prior samples, for a person to look at."""
    tiles = []
    for it in items:
        img = cv2.imread(str(out / it["image"]))
        pose = cv2.imread(str(out / it["pose_map"]))
        tiles.append(np.concatenate([pose, img], axis=1))
    cols = 4
    while len(tiles) % cols:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.concatenate(tiles[r : r + cols], axis=1) for r in range(0, len(tiles), cols)]
    cv2.imwrite(str(out / "contact_sheet.png"), np.concatenate(rows, axis=0))
