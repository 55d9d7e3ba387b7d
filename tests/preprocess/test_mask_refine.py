import cv2
import numpy as np

from pfavatar.preprocess.mask_refine import grabcut_mask
from pfavatar.preprocess.segment import SegmentConfig, segment_photo


def _scene(seed: int = 0):
    """A striped figure (head, trunk, two legs) on a noisy, colourful background, its true mask,
    and a segmenter-like probability: the truth grown by 6 px at 0.5-0.8 (on synth5, MediaPipe's
    upsampled masks spill between the legs and around the body at probabilities of 0.52-0.9)."""
    rng = np.random.default_rng(seed)
    H, W = 256, 192
    img = (rng.uniform(0, 1, (H // 8, W // 8, 3)) * 255).astype(np.uint8)
    img = cv2.resize(img, (W, H), interpolation=cv2.INTER_NEAREST)
    img = np.clip(img.astype(np.int16) + rng.integers(-25, 25, (H, W, 3)), 0, 255).astype(np.uint8)
    truth = np.zeros((H, W), np.uint8)
    cv2.circle(truth, (96, 40), 18, 1, -1)
    cv2.rectangle(truth, (70, 60), (122, 150), 1, -1)
    cv2.rectangle(truth, (72, 150), (90, 240), 1, -1)
    cv2.rectangle(truth, (102, 150), (120, 240), 1, -1)
    stripes = np.where((np.arange(H) // 8) % 2 == 0, 20, 235).astype(np.uint8)[:, None, None].repeat(W, 1).repeat(3, 2)
    img[truth > 0] = stripes[truth > 0]
    grown = cv2.dilate(truth, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (13, 13)))
    prob = 0.8 * cv2.GaussianBlur(grown.astype(np.float32), (9, 9), 0)
    prob[truth > 0] = 0.97
    return img, truth > 0, prob


def _iou(a, b):
    return (a & b).sum() / (a | b).sum()


def test_grabcut_pulls_a_spilled_mask_back_to_the_person():
    img, truth, prob = _scene()
    raw = prob > 0.5
    refined = grabcut_mask(img, prob, 0.5, 3, 0.006)
    assert refined is not None
    assert _iou(raw, truth) < 0.85
    assert _iou(refined, truth) > _iou(raw, truth) + 0.08
    assert (refined & ~truth).sum() < 0.4 * (raw & ~truth).sum()  # most of the spill is gone
    assert (truth & ~refined).sum() < 0.02 * truth.sum()  # and the person is kept


def test_refined_mask_never_reaches_past_the_allowed_growth():
    """A patch of the outfit's stripes on the wall, which the segmenter doubts a little: free
    to grow, GrabCut would take it."""
    img, truth, prob = _scene(1)
    img[150:240, 150:185] = img[60:150, 75:110]
    prob = np.where(truth, 0.97, 0.05).astype(np.float32)
    refined = grabcut_mask(img, prob, 0.5, 3, 0.02)
    r = round(0.02 * 256)
    reach = cv2.dilate(truth.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))) > 0
    assert refined is not None and not (refined & ~reach).any()
    assert refined[150:240, 150:185].sum() == 0


def test_a_refinement_that_drops_the_person_falls_back_to_the_segmenter():
    """A figure the colour of the wall: GrabCut would hand most of the mask to the background."""
    rng = np.random.default_rng(2)
    img = np.clip(np.full((128, 128, 3), (40, 60, 200), np.int16) + rng.integers(-10, 10, (128, 128, 3)), 0, 255).astype(np.uint8)
    img[60:70, 60:70] = (230, 30, 30)  # the only part that differs: the segmenter's sure core
    prob = np.zeros((128, 128), np.float32)
    prob[30:100, 40:90] = 0.7
    prob[60:70, 60:70] = 0.99
    assert grabcut_mask(img, prob, 0.5, 3, 0.006) is None


def test_segment_photo_refines_when_asked():
    img, truth, prob = _scene(3)
    segmenter = lambda rgb: prob  # noqa: E731
    raw = segment_photo(img, None, segmenter, SegmentConfig())
    refined = segment_photo(img, None, segmenter, SegmentConfig(refine="grabcut"))
    assert (raw == (prob > 0.5)).all()
    assert _iou(refined, truth) > _iou(raw, truth) + 0.05
