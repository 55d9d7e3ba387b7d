"""Person segmentation: one foreground mask per photo, and the people-count check.

Backends: MediaPipe pose segmentation (default; the mask of the detected person), MediaPipe
selfie segmentation, or SAM from a local transformers folder prompted with the person box.
A given alpha channel wins over any backend. Photos with no person, or with several people
and none dominant, are rejected with that reason.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal, Protocol

import cv2
import numpy as np
from annotated_types import Interval

from pfavatar.config import Count, Fraction, NonNegativeInt
from pfavatar.errors import ConfigError
from pfavatar.preprocess import mediapipe_models as mpm
from pfavatar.preprocess.mask_refine import grabcut_mask

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SegmentConfig:
    backend: Literal["mediapipe_pose", "mediapipe_selfie", "sam"] = "mediapipe_pose"  # mask model
    sam_path: str = ""  # local transformers SAM folder (backend: sam)
    threshold: Annotated[float, Interval(gt=0, lt=1)] = 0.5  # mask probability above which a pixel is the person
    min_person_fraction: Fraction = 0.02  # a mask smaller than this share of the image = no person
    dominance_ratio: Annotated[float, Interval(gt=0, le=1)] = 0.6  # second person / largest person area above this = no dominant one
    min_detection_confidence: Fraction = 0.5  # MediaPipe person/face detection confidence
    feather_px: NonNegativeInt = 0  # blur radius of the mask edge in the masked RGBA image
    refine: Literal["none", "grabcut"] = "none"  # grabcut: snap the segmenter's uncertain mask border to the photo's edges (`pfavatar.preprocess.mask_refine`)
    refine_iterations: Count = 3  # GrabCut iterations
    refine_grow: Fraction = 0.006  # how far the refined mask may reach beyond the segmenter's (x the image's longer side)

    def __post_init__(self):
        if self.backend == "sam" and not self.sam_path:
            raise ValueError("backend 'sam' needs sam_path (a local transformers SAM folder)")


class Rejected(Exception):
    """This photo is unusable for the given reason."""


class Segmenter(Protocol):
    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        """uint8 RGB HxWx3 -> person probability HxW float32 in [0, 1]; Rejected if none."""


class MediaPipePoseSegmenter:
    def __init__(self, cfg: SegmentConfig):
        self.cfg = cfg

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        res = mpm.pose_model(self.cfg.min_detection_confidence, True).process(rgb)
        if res.pose_landmarks is None or res.segmentation_mask is None:
            raise Rejected("no person found")
        return np.asarray(res.segmentation_mask, dtype=np.float32)


class MediaPipeSelfieSegmenter:
    def __init__(self, cfg: SegmentConfig):
        self.cfg = cfg

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        return np.asarray(mpm.selfie_model().process(rgb).segmentation_mask, dtype=np.float32)


class SamSegmenter:
    """SAM (transformers SamModel) from a local folder, prompted with the person's box."""

    def __init__(self, cfg: SegmentConfig):
        from transformers import SamModel, SamProcessor

        path = Path(cfg.sam_path)
        if not path.is_dir():
            raise ConfigError(f"segment.sam_path: {path} is not a folder with a transformers SAM model")
        try:
            self.model = SamModel.from_pretrained(path, local_files_only=True).eval()
            self.processor = SamProcessor.from_pretrained(path, local_files_only=True)
        except (OSError, ValueError) as exc:
            raise ConfigError(f"segment.sam_path: cannot load SAM from {path} ({exc})") from None
        self.cfg = cfg

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        import torch

        box = person_box(rgb, self.cfg)
        inputs = self.processor(images=rgb, input_boxes=[[box]], return_tensors="pt")
        with torch.no_grad():
            out = self.model(**inputs, multimask_output=False)
        masks = self.processor.image_processor.post_process_masks(
            out.pred_masks, inputs["original_sizes"], inputs["reshaped_input_sizes"], binarize=False
        )
        return torch.sigmoid(masks[0][0, 0]).numpy().astype(np.float32)


def person_box(rgb: np.ndarray, cfg: SegmentConfig) -> list[float]:
    """Box of the person from MediaPipe pose landmarks (the SAM prompt)."""
    res = mpm.pose_model(cfg.min_detection_confidence, False).process(rgb)
    if res.pose_landmarks is None:
        raise Rejected("no person found")
    h, w = rgb.shape[:2]
    pts = np.array([[lm.x * w, lm.y * h] for lm in res.pose_landmarks.landmark])
    lo, hi = pts.min(0), pts.max(0)
    pad = 0.1 * (hi - lo)
    lo, hi = np.maximum(lo - pad, 0), np.minimum(hi + pad, [w - 1, h - 1])
    return [float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])]


BACKENDS = {"mediapipe_pose": MediaPipePoseSegmenter, "mediapipe_selfie": MediaPipeSelfieSegmenter, "sam": SamSegmenter}


def make_segmenter(cfg: SegmentConfig) -> Segmenter:
    return BACKENDS[cfg.backend](cfg)


def people_areas(rgb: np.ndarray, cfg: SegmentConfig) -> list[float]:
    """Image fractions of the people seen, largest first: selfie-segmentation blobs, and
    faces (two people standing together merge into one blob, their faces do not)."""
    h, w = rgb.shape[:2]
    prob = mpm.selfie_model().process(rgb).segmentation_mask
    n, _, stats, _ = cv2.connectedComponentsWithStats((prob > cfg.threshold).astype(np.uint8), connectivity=8)
    blobs = sorted((stats[i, cv2.CC_STAT_AREA] / (h * w) for i in range(1, n)), reverse=True)
    blobs = [a for a in blobs if a >= cfg.min_person_fraction]
    faces = mpm.face_model(cfg.min_detection_confidence).process(rgb).detections or []
    face_areas = sorted(
        (d.location_data.relative_bounding_box.width * d.location_data.relative_bounding_box.height for d in faces),
        reverse=True,
    )
    return blobs if len(blobs) >= len(face_areas) else face_areas


def check_single_person(rgb: np.ndarray, cfg: SegmentConfig) -> None:
    areas = people_areas(rgb, cfg)
    if len(areas) >= 2 and areas[1] / areas[0] > cfg.dominance_ratio:
        raise Rejected(f"several people ({len(areas)}) and no dominant one")


def keep_main_component(mask: np.ndarray) -> np.ndarray:
    """Keep the largest connected region of a binary mask (drops bystander fragments)."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n <= 2:
        return mask.astype(bool)
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return labels == largest


def segment_photo(rgb: np.ndarray, alpha: np.ndarray | None, segmenter: Segmenter, cfg: SegmentConfig) -> np.ndarray:
    """Binary person mask (bool HxW) of one photo; Rejected with the reason if unusable."""
    if alpha is not None:
        mask = alpha > cfg.threshold
    else:
        check_single_person(rgb, cfg)
        prob = segmenter(rgb)
        refined = grabcut_mask(rgb, prob, cfg.threshold, cfg.refine_iterations, cfg.refine_grow) if cfg.refine == "grabcut" else None
        mask = keep_main_component(prob > cfg.threshold if refined is None else refined)
    if mask.mean() < cfg.min_person_fraction:
        raise Rejected("no person found" if alpha is None else "alpha mask is (almost) empty")
    return mask


def masked_rgba(rgb: np.ndarray, mask: np.ndarray, feather_px: int) -> np.ndarray:
    a = mask.astype(np.float32)
    if feather_px > 0:
        k = 2 * feather_px + 1
        a = cv2.GaussianBlur(a, (k, k), 0) * a.clip(0, 1)
    return np.concatenate([rgb.astype(np.float32) / 255.0 * a[..., None], a[..., None]], axis=-1)
