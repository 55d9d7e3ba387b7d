"""The ControlBooth sample grid: the subject in novel poses and views beside the base model.

Rows: skeleton map, personalized model, base model (same prompt, same seed). The skeleton maps
are the canonical body model's, in a walk pose and its A-pose (`skeletons.grid_skeletons`), so
the grid conditions on what the priors and BoothAvatar's SDS condition on. The personalized
weights are read back from the saved output folder through `apply_personalization`, the path
every later consumer (SDS, a user's diffusers pipeline) takes.
"""

from __future__ import annotations

import copy
from pathlib import Path

import cv2
import numpy as np
import torch

from pfavatar.body.config import BodyConfig
from pfavatar.diffusion import skeletons
from pfavatar.diffusion.backends import (
    DiffusionConfig, autocast, autocast_dtype, cast_frozen, device_of, load_components, make_pipeline,
)
from pfavatar.diffusion.guidance import apply_personalization
from pfavatar.io.images import to_uint8

VIEW_PHRASES = {"front": "front view", "side": "side view", "back": "back view", "apose": "front view, A-pose"}


def _generate(pipe, prompts, controls, size, steps, guidance, seed, device, dtype) -> np.ndarray:
    gens = [torch.Generator("cpu").manual_seed(seed + i) for i in range(len(prompts))]
    kw = dict(prompt=prompts, height=size, width=size, num_inference_steps=steps, guidance_scale=guidance,
              generator=gens, output_type="np")
    if controls is not None:
        kw["image"] = controls
    with torch.no_grad(), autocast(device, dtype):
        return pipe(**kw).images


def novel_pose_samples(
    backend: DiffusionConfig, folder: Path, cfg, prompts: list[str], maps: np.ndarray, seed: int, root: Path | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(personalized, base model) images (N, H, W, 3) in [0, 1] for prompts and skeleton maps
    (N, H, W, 3 uint8; ignored without pose conditioning), image i with seed `seed + i`; `cfg` is
    the ControlBoothConfig the weights in `folder` were trained with."""
    controls = torch.from_numpy(maps).permute(0, 3, 1, 2).float() / 255.0 if cfg.pose_conditioning else None
    device = device_of(backend)
    dtype = autocast_dtype(backend, device)
    base = load_components(backend, pose_conditioning=cfg.pose_conditioning, root=root)
    personal = copy.copy(base)
    kind = apply_personalization(personal, folder)  # LoRA: injected into the shared modules
    cast_frozen(personal, device, dtype)
    cast_frozen(base, device, dtype)
    pipe = make_pipeline(personal, cfg.sample_sampler)
    args = (cfg.resolution, cfg.sample_steps, cfg.sample_guidance, seed, device, dtype)
    pers = _generate(pipe, prompts, controls, *args)
    if kind == "lora":
        pipe.disable_lora()
        ref = _generate(pipe, prompts, controls, *args)
        pipe.enable_lora()
    else:
        ref = _generate(make_pipeline(base, cfg.sample_sampler), prompts, controls, *args)
    return pers, ref


def sample_grid(
    backend: DiffusionConfig, folder: Path, cfg, token: str, class_word: str, out_png: Path, root: Path | None = None,
    body: BodyConfig = BodyConfig(),
) -> list[str]:
    """Write the grid PNG; `cfg` is the ControlBoothConfig, `body` the body whose skeletons it
    shows. Returns the prompts used."""
    views = skeletons.grid_skeletons(cfg.resolution, cfg.sample_views, body)
    prompts = [cfg.sample_prompt.format(token=token, class_word=class_word, view=VIEW_PHRASES.get(v, v)) for v, _ in views]
    maps = np.stack([m for _, m in views])
    pers, ref = novel_pose_samples(backend, folder, cfg, prompts, maps, cfg.sample_seed, root)
    rows = [maps, to_uint8(pers), to_uint8(ref)]
    labels = ["skeleton", "personalized", "base model"]
    _write_grid(out_png, rows, labels, [v for v, _ in views])
    return prompts




def _write_grid(path: Path, rows: list[np.ndarray], labels: list[str], cols: list[str]) -> None:
    size = rows[0].shape[1]
    tile = max(size, 128)  # tiny models sample small images: upscale so a person can look
    label_w, head_h = 110, 22
    h = head_h + tile * len(rows)
    w = label_w + tile * len(cols)
    canvas = np.full((h, w, 3), 255, np.uint8)
    for j, name in enumerate(cols):
        cv2.putText(canvas, name, (label_w + j * tile + 4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    for i, (row, label) in enumerate(zip(rows, labels)):
        y = head_h + i * tile
        cv2.putText(canvas, label, (4, y + tile // 2), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        for j, img in enumerate(row):
            interp = cv2.INTER_NEAREST if tile > size else cv2.INTER_AREA
            canvas[y : y + tile, label_w + j * tile : label_w + (j + 1) * tile] = cv2.resize(img, (tile, tile), interpolation=interp)
    path = Path(path)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(canvas, cv2.COLOR_RGB2BGR))
    if not ok:
        raise OSError(f"{path}: could not encode PNG")
    path.write_bytes(buf.tobytes())
