"""Identity metrics: CLIP-I, CLIP-T and DINO of generated or rendered images against the album.

Definitions (as DreamBooth / ImagenHub; raw cosines, not torchmetrics' `max(100 cos, 0)`):

- CLIP-I = mean over every pair (g, a) of cos(E(g), E(a)), g a generated/rendered image, a an
  album photo, E the CLIP ViT-B/32 image embedding (projected). Pre-processing: shorter side
  resized to 224 (bicubic, antialiased), centre crop 224, CLIP's mean/std.
- DINO = the same mean pairwise cosine with E the DINO ViT-S/16 CLS token (last hidden state);
  pre-processing: shorter side resized to 256, centre crop 224, ImageNet mean/std. (Sizes scale
  with the model's `image_size`, so tiny test models go through the same code.)
- CLIP-T = mean over g of cos(E_image(g), E_text(prompt of g)).
- body: the whole image (album photos: the person composited over white, as ControlBooth trains
  on them); head: the square head crop found from the OpenPose face keypoints (nose, eyes, ears;
  `pfavatar.preprocess.crops.head_box`), images without a visible face left out; CLIP-T of a head
  crop uses the head prompt. A figure with no image pair is None.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from pfavatar.io.images import crop_square
from pfavatar.preprocess.crops import CropsConfig, head_box

CLIP_MEAN, CLIP_STD = (0.48145466, 0.4578275, 0.40821073), (0.26862954, 0.26130258, 0.27577711)
IMAGENET_MEAN, IMAGENET_STD = (0.485, 0.456, 0.406), (0.229, 0.224, 0.225)


def head_crop(img: np.ndarray, keypoints: np.ndarray | None, scale: float, min_face_px: int, size: int) -> np.ndarray | None:
    """The head crop (size x size) of an HWC image from its OpenPose-18 keypoints (18 x 3,
    pixels), or None without a usable face."""
    if keypoints is None:
        return None
    cfg = replace(CropsConfig(), scale=scale, min_face_px=min_face_px, size=max(32, size))
    box = head_box(np.asarray(keypoints, np.float64), img.shape[1], img.shape[0], cfg)
    return None if box is None else crop_square(img, box, size)


def preprocess(images: list[np.ndarray], resize: int, crop: int, mean, std, device: torch.device) -> torch.Tensor:
    """HWC [0,1] images -> BCHW: shorter side to `resize` (bicubic), centre crop `crop`, normalise."""
    out = []
    for img in images:
        x = torch.from_numpy(np.ascontiguousarray(img, np.float32)).permute(2, 0, 1)[None]
        h, w = x.shape[-2:]
        s = resize / min(h, w)
        x = torch.nn.functional.interpolate(x, size=(max(crop, round(h * s)), max(crop, round(w * s))), mode="bicubic",
                                            antialias=True, align_corners=False).clamp(0, 1)
        top, left = (x.shape[-2] - crop) // 2, (x.shape[-1] - crop) // 2
        out.append(x[..., top : top + crop, left : left + crop])
    x = torch.cat(out)
    return ((x - torch.tensor(mean)[:, None, None]) / torch.tensor(std)[:, None, None]).to(device)


@torch.no_grad()
def clip_image_embeddings(clip, images: list[np.ndarray]) -> torch.Tensor:
    model, _ = clip
    size = model.config.vision_config.image_size
    x = preprocess(images, size, size, CLIP_MEAN, CLIP_STD, model.device)
    return torch.nn.functional.normalize(model.get_image_features(pixel_values=x).pooler_output, dim=-1)


@torch.no_grad()
def clip_text_embeddings(clip, prompts: list[str]) -> torch.Tensor:
    model, tokenizer = clip
    tok = tokenizer(prompts, padding=True, truncation=True, return_tensors="pt").to(model.device)
    out = model.get_text_features(input_ids=tok.input_ids, attention_mask=tok.attention_mask).pooler_output
    return torch.nn.functional.normalize(out, dim=-1)


@torch.no_grad()
def dino_embeddings(dino, images: list[np.ndarray]) -> torch.Tensor:
    crop = dino.config.image_size
    x = preprocess(images, round(crop * 256 / 224), crop, IMAGENET_MEAN, IMAGENET_STD, dino.device)
    return torch.nn.functional.normalize(dino(pixel_values=x).last_hidden_state[:, 0], dim=-1)


def mean_pairwise_cosine(a: torch.Tensor, b: torch.Tensor) -> float | None:
    """Mean of cos(a_i, b_j) over all i, j (rows already unit length); None if a side is empty."""
    if len(a) == 0 or len(b) == 0:
        return None
    return float((a @ b.T).mean())


def _pairs_cosine(a: torch.Tensor, b: torch.Tensor) -> float | None:
    return float((a * b).sum(-1).mean()) if len(a) else None


def identity_scores(networks, generated: list[dict], album: list[dict], cfg) -> dict:
    """{clip_i, dino, clip_t} x {body, head} of `generated` against `album`.

    Each item: {"image": HWC [0,1], "keypoints": (18, 3) or None}, generated ones also
    {"prompt": str, "head_prompt": str}. Unavailable networks give None figures."""
    def heads(items):
        out = []
        for it in items:
            crop = head_crop(it["image"], it.get("keypoints"), cfg.head_scale, cfg.head_min_face_px, cfg.head_size)
            if crop is not None:
                out.append({**it, "image": crop, "prompt": it.get("head_prompt", "")})
        return out

    parts = {"body": (generated, album), "head": (heads(generated), heads(album))}
    scores: dict[str, dict[str, float | None]] = {"clip_i": {}, "dino": {}, "clip_t": {}}
    counts = {part: {"generated": len(g), "album": len(a)} for part, (g, a) in parts.items()}
    for part, (gen, alb) in parts.items():
        for key in scores:
            scores[key][part] = None
        if not gen:
            continue
        g_imgs, a_imgs = [it["image"] for it in gen], [it["image"] for it in alb]
        if networks.clip is not None:
            g = clip_image_embeddings(networks.clip, g_imgs)
            if a_imgs:
                scores["clip_i"][part] = mean_pairwise_cosine(g, clip_image_embeddings(networks.clip, a_imgs))
            scores["clip_t"][part] = _pairs_cosine(g, clip_text_embeddings(networks.clip, [it["prompt"] for it in gen]))
        if networks.dino is not None and a_imgs:
            scores["dino"][part] = mean_pairwise_cosine(dino_embeddings(networks.dino, g_imgs), dino_embeddings(networks.dino, a_imgs))
    return {**scores, "counts": counts}
