"""Training tuples (image, skeleton map, caption) for ControlBooth: the album and the prior set.

Album samples come from `prep/<subject>/samples.json` (paths relative to results/). Each is
cropped to a square around the person mask's bounding box (plus a margin, padded where the
square leaves the photo) and resized to the training resolution; the skeleton map is redrawn
at that resolution from the sample's keypoints with `draw_skeleton` (the same drawing SDS
conditions on), or resampled from the stored map when the keypoints are unavailable.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from pfavatar.errors import InputError
from pfavatar.io.images import crop_square, read_image
from pfavatar.pose.openpose import draw_skeleton

log = logging.getLogger(__name__)


@dataclass
class TupleSet:
    """N training tuples as tensors: images in [-1, 1], controls in [0, 1], masks in {0, 1}."""

    ids: list[str]
    kinds: list[str]
    captions: list[str]
    images: torch.Tensor  # (N, 3, R, R)
    controls: torch.Tensor  # (N, 3, R, R)
    masks: torch.Tensor  # (N, 1, R, R)

    def __len__(self) -> int:
        return len(self.ids)






def square_box(mask: np.ndarray, margin: float) -> tuple[int, int, int]:
    """(x0, y0, side) of a square around the mask's bounding box, grown by `margin` per side."""
    h, w = mask.shape
    ys, xs = np.nonzero(mask > 0.5)
    if len(xs) == 0:
        x0, x1, y0, y1 = 0, w, 0, h
    else:
        x0, x1, y0, y1 = xs.min(), xs.max() + 1, ys.min(), ys.max() + 1
    side = int(round(max(x1 - x0, y1 - y0) * (1 + 2 * margin)))
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    return int(round(cx - side / 2)), int(round(cy - side / 2)), max(side, 1)




def _skeleton(sample: dict, root: Path, box: tuple[int, int, int], size: int, shape: tuple[int, int]) -> np.ndarray:
    """The sample's skeleton map in the crop: redrawn from keypoints if present, else resampled."""
    kp_path = sample.get("keypoints")
    if kp_path and (root / kp_path).exists():
        data = json.loads((root / kp_path).read_text())
        x0, y0, side = box
        s = size / side

        def move(points):
            if points is None:
                return None
            p = np.array(points, dtype=np.float64)
            p[:, 0] = (p[:, 0] - x0) * s
            p[:, 1] = (p[:, 1] - y0) * s
            return p

        hands = data.get("hands") or {}
        hl, hr = move(hands.get("left")), move(hands.get("right"))
        return draw_skeleton(move(data["body"]), size, size, hands=(hl, hr) if hl is not None or hr is not None else None)
    pose = read_image(root / sample["pose_map"])
    if pose.shape[:2] != shape:
        raise InputError(f"{root / sample['pose_map']}: pose map size differs from its image")
    return (crop_square(pose, box, size, 0.0) * 255).round().astype(np.uint8)


def load_album(
    samples_json: Path, root: Path, resolution: int, margin: float, background: str, use_head_data: bool
) -> TupleSet:
    """Album tuples at `resolution`. `background` "white" composites the person onto white."""
    samples_json = Path(samples_json)
    try:
        meta = json.loads(samples_json.read_text())
        samples = meta["samples"]
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(f"{samples_json}: not a readable samples.json ({exc})") from None
    rows = {k: [] for k in ("ids", "kinds", "captions", "images", "controls", "masks")}
    for s in samples:
        if s.get("kind", "photo") == "head" and not use_head_data:
            continue
        img = read_image(root / s["image"])
        mask = read_image(root / s["mask"], "gray")
        if mask.shape != img.shape[:2]:
            raise InputError(f"{root / s['mask']}: mask size {mask.shape[::-1]} differs from its image {img.shape[1::-1]}")
        box = square_box(mask, margin)
        if background == "white":
            img = img * mask[..., None] + (1.0 - mask[..., None])
            pad = 1.0
        else:
            pad = "replicate"
        rows["images"].append(crop_square(img, box, resolution, pad))
        rows["masks"].append(crop_square(mask[..., None], box, resolution, 0.0)[..., 0])
        rows["controls"].append(_skeleton(s, root, box, resolution, img.shape[:2]).astype(np.float32) / 255.0)
        rows["ids"].append(s["id"])
        rows["kinds"].append(s.get("kind", "photo"))
        rows["captions"].append(s["caption"])
    if not rows["ids"]:
        raise InputError(f"{samples_json}: no usable training samples")
    log.info("album: %d samples (%d head crops)", len(rows["ids"]), rows["kinds"].count("head"))
    return _tensors(rows)


def load_priors(folder: Path, resolution: int) -> TupleSet:
    """The prior set written by `priors.generate_priors` (index.json + images/ + poses/)."""
    folder = Path(folder)
    try:
        index = json.loads((folder / "index.json").read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"{folder}: not a prior set ({exc})") from None
    rows = {k: [] for k in ("ids", "kinds", "captions", "images", "controls", "masks")}
    for item in index["items"]:
        img = read_image(folder / item["image"])
        if img.shape[:2] != (resolution, resolution):
            img = cv2.resize(img, (resolution, resolution), interpolation=cv2.INTER_AREA)
        pose = read_image(folder / item["pose_map"])
        if pose.shape[:2] != (resolution, resolution):
            pose = cv2.resize(pose, (resolution, resolution), interpolation=cv2.INTER_AREA)
        rows["images"].append(img)
        rows["controls"].append(pose)
        rows["masks"].append(np.ones((resolution, resolution), np.float32))
        rows["ids"].append(item["id"])
        rows["kinds"].append("prior")
        rows["captions"].append(item["prompt"])
    if not rows["ids"]:
        raise InputError(f"{folder}: the prior set is empty")
    return _tensors(rows)


def _tensors(rows: dict) -> TupleSet:
    def stack(arrs):
        return torch.from_numpy(np.stack(arrs)).float()

    return TupleSet(
        ids=rows["ids"],
        kinds=rows["kinds"],
        captions=rows["captions"],
        images=stack(rows["images"]).permute(0, 3, 1, 2) * 2.0 - 1.0,
        controls=stack(rows["controls"]).permute(0, 3, 1, 2).contiguous(),
        masks=stack(rows["masks"])[:, None],
    )
