"""Snapping a segmenter's person mask to the photo's own edges (GrabCut; `segment.refine`).

MediaPipe's person masks are predicted at 256 px and upsampled: on synth5 they spill up to 14 %
of their area onto the background, between the legs, around the arms and hair, where the album
term takes a background colour for the person's and the body fit's silhouette term pulls the body.
GrabCut re-labels the mask's uncertain border by colour models of the person and of the
background around it: pixels the segmenter is sure of stay as they are, the rest go to whichever
colour model explains them better. On synth5 the masks came out closer to the true ones, the
avatars did not (docs/method.md), so the refinement is an option.
"""

from __future__ import annotations

import logging

import cv2
import numpy as np

log = logging.getLogger(__name__)

SURE_PERSON = 0.95  # segmenter probability above which a pixel is the person, whatever its colour
SURE_BACKGROUND = 0.02  # ... below which it is background
MIN_KEPT = 0.7  # a refined mask that keeps less of the segmenter's mask than this is a failed refinement


def grabcut_mask(rgb: np.ndarray, prob: np.ndarray, threshold: float, iterations: int, grow: float) -> np.ndarray | None:
    """The person mask (bool HxW) after GrabCut on `rgb` (uint8 HxWx3), seeded by the
    segmenter's probability `prob` (HxW, the person above `threshold`): sure where the segmenter
    is sure, probable elsewhere, and the mask may grow by at most `grow` x the image's longer
    side (GrabCut left free to grow took a wall of the outfit's colour).
    None when the refinement cannot be trusted: no sure person or background to learn colours
    from, or a result that drops more than 1 - MIN_KEPT of the segmenter's mask (an outfit the
    colour of the wall)."""
    raw = prob > threshold
    seeds = np.full(prob.shape, cv2.GC_BGD, np.uint8)
    r = max(1, round(grow * max(prob.shape)))
    near = cv2.dilate(raw.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))) > 0
    seeds[near & (prob > SURE_BACKGROUND)] = cv2.GC_PR_BGD
    seeds[raw] = cv2.GC_PR_FGD
    seeds[prob >= SURE_PERSON] = cv2.GC_FGD
    if not (seeds == cv2.GC_FGD).any() or not (seeds == cv2.GC_BGD).any() or not raw.any():
        return None
    bg, fg = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.grabCut(np.ascontiguousarray(rgb[..., :3], dtype=np.uint8), seeds, None, bg, fg, iterations, cv2.GC_INIT_WITH_MASK)
    mask = (seeds == cv2.GC_FGD) | (seeds == cv2.GC_PR_FGD)
    kept = (mask & raw).sum() / raw.sum()
    if kept < MIN_KEPT:
        log.info("GrabCut kept only %.0f%% of the segmenter's mask: the segmenter's mask is used", 100 * kept)
        return None
    return mask
