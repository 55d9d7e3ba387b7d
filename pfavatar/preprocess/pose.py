"""Pose maps: MediaPipe BlazePose 33 (+ hands) -> OpenPose-18 keypoints -> skeleton image.

BlazePose "left" is the person's left, as in OpenPose. Neck = mid-shoulders. A joint is
omitted (confidence 0) when its visibility is below the threshold or it lies outside the
frame: truncation is the norm in OOTD photos, and ControlNet reads a missing joint as
"not in view". Hands are matched to the body's wrists by distance, not by MediaPipe's
handedness label (which assumes a mirrored selfie).

With `flip_test` (off by default) the detector also sees the photo mirrored, and the two
detections, mapped back and matched left to right, are averaged: a standard test-time
augmentation that takes part of the detector's noise away (the median keypoint error against
the true keypoints fell 11-13 % on synthetic albums), though the body fit and the avatar built on
it did not improve (docs/method.md). Where the two disagree by more than `flip_max_disagreement` the
photo keeps its plain detection: one of the two lost the person, and an average of two
different bodies is neither.

The record also says whether the photo shows the person's face: a BlazeFace detection over
the head keypoints. BlazePose reports the nose and eyes as visible on back views too (it
infers them), so its keypoints cannot tell a back view from a front view with left and right
swapped; a face detector only fires on a face. The body fit uses it to rule out facing away,
and the direction the face points (`face.direction`, `pfavatar.preprocess.face_direction`) to
turn the head.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np
from annotated_types import Interval

from pfavatar.config import Fraction, NonNegative
from pfavatar.pose.openpose import HAND_NUM_KEYPOINTS, NUM_KEYPOINTS, draw_skeleton
from pfavatar.preprocess import mediapipe_models as mpm
from pfavatar.preprocess.face_direction import face_direction
from pfavatar.preprocess.segment import Rejected

# OpenPose-18 index -> BlazePose-33 index (neck, 1, is the shoulders' midpoint).
OPENPOSE_FROM_BLAZEPOSE = {
    0: 0, 2: 12, 3: 14, 4: 16, 5: 11, 6: 13, 7: 15, 8: 24, 9: 26, 10: 28,
    11: 23, 12: 25, 13: 27, 14: 5, 15: 2, 16: 8, 17: 7,
}
BLAZEPOSE_WRIST = {"left": 15, "right": 16}
# BlazePose-33 index -> the landmark the person's other side has (nose and centre map to themselves).
BLAZEPOSE_MIRROR = (0, 4, 5, 6, 1, 2, 3, 8, 7, 10, 9, 12, 11, 14, 13, 16, 15, 18, 17, 20, 19, 22, 21, 24, 23, 26, 25,
                    28, 27, 30, 29, 32, 31)
HEAD_KEYPOINTS = (0, 14, 15, 16, 17)  # OpenPose nose, eyes, ears


@dataclass(frozen=True)
class PoseConfig:
    min_visibility: Fraction = 0.5  # BlazePose visibility below which a joint is omitted
    min_detection_confidence: Fraction = 0.5  # MediaPipe person detection confidence
    hands: bool = True  # detect hand landmarks and draw them
    min_hand_confidence: Fraction = 0.5  # MediaPipe hand detection confidence
    hand_wrist_max_dist: NonNegative = 0.25  # a hand is kept if its wrist is this close to the body wrist (x image diagonal)
    masked_input: bool = False  # detect on the person-masked photo (helps in heavy clutter)
    min_keypoints: Annotated[int, Interval(ge=0, le=18)] = 4  # photos with fewer visible body joints are rejected
    face_confidence: Fraction = 0.6  # a BlazeFace face this sure, over the head keypoints, marks the photo as showing the face (1 = never)
    face_mesh: bool = True  # record which way that face points (Face Mesh on a crop around its box): the body fit turns the head to it, and counts a face Face Mesh cannot find there as not seen
    flip_test: bool = False  # also detect on the mirrored photo and average the two detections (test-time augmentation)
    flip_max_disagreement: Fraction = 0.1  # ... unless they disagree by more than this fraction of the person's size (mean over landmarks): then the plain detection alone


def openpose_order(landmarks: np.ndarray) -> np.ndarray:
    """(33, C) BlazePose landmarks, visibility last -> (18, C) in OpenPose order (the neck is
    the shoulders' midpoint, as visible as the less visible shoulder)."""
    out = np.zeros((NUM_KEYPOINTS, landmarks.shape[1]), dtype=np.float64)
    for op, bp in OPENPOSE_FROM_BLAZEPOSE.items():
        out[op] = landmarks[bp]
    r, l = landmarks[12], landmarks[11]
    out[1, :-1] = (r[:-1] + l[:-1]) / 2
    out[1, -1] = min(r[-1], l[-1])
    return out


def blazepose_to_openpose(landmarks: np.ndarray, width: int, height: int, min_visibility: float) -> np.ndarray:
    """(33, 4) BlazePose [x_px, y_px, z, visibility] -> (18, 3) OpenPose [x, y, conf]."""
    kp = openpose_order(landmarks[:, [0, 1, 3]])
    inside = (kp[:, 0] >= 0) & (kp[:, 0] < width) & (kp[:, 1] >= 0) & (kp[:, 1] < height)
    keep = inside & (kp[:, 2] >= min_visibility)
    kp[~keep] = 0.0
    return kp


def _detect_once(rgb: np.ndarray, cfg: PoseConfig) -> tuple[np.ndarray, np.ndarray | None]:
    """BlazePose landmarks in pixels (33, 4) [x, y, z, visibility] and world landmarks (33, 4)
    (None if absent); Rejected if no person."""
    h, w = rgb.shape[:2]
    res = mpm.pose_model(cfg.min_detection_confidence, False).process(np.ascontiguousarray(rgb))
    if res.pose_landmarks is None:
        raise Rejected("no person found by the pose detector")
    lms = np.array([[p.x * w, p.y * h, p.z * w, p.visibility] for p in res.pose_landmarks.landmark])
    world = None
    if res.pose_world_landmarks is not None:
        world = np.array([[p.x, p.y, p.z, p.visibility] for p in res.pose_world_landmarks.landmark])
    return lms, world


def unmirror(lms: np.ndarray, width: int | None) -> np.ndarray:
    """Landmarks (33, C) detected on the mirrored photo, in the photo's own frame: x flipped
    (about the image of `width` px; about 0 for world landmarks, width None) and each side's
    landmarks handed back to that side."""
    out = lms[list(BLAZEPOSE_MIRROR)].copy()
    out[:, 0] = (width - out[:, 0]) if width is not None else -out[:, 0]
    return out


def match_flipped(plain: np.ndarray, flipped: np.ndarray, max_disagreement: float) -> bool | None:
    """How an unmirrored detection (33, C) matches a plain one: False as given, True with its
    sides swapped (a detector may swap the sides of one of the two), None when neither matches
    within `max_disagreement` x the person's size (mean landmark distance)."""
    size = float(np.ptp(plain[:, :2], axis=0).max()) or 1.0
    apart = [float(np.linalg.norm(plain[:, :2] - f[:, :2], axis=1).mean()) / size
             for f in (flipped, flipped[list(BLAZEPOSE_MIRROR)])]
    return None if min(apart) > max_disagreement else apart[1] < apart[0]


def detect_body(rgb: np.ndarray, cfg: PoseConfig) -> tuple[np.ndarray, np.ndarray | None]:
    """BlazePose landmarks in pixels (33, 4) and world landmarks (33, 4); Rejected if none.
    With `flip_test`, averaged with the mirrored photo's (module docstring)."""
    lms, world = _detect_once(rgb, cfg)
    if not cfg.flip_test:
        return lms, world
    try:
        f_lms, f_world = _detect_once(rgb[:, ::-1], cfg)
    except Rejected:
        return lms, world
    f_lms = unmirror(f_lms, rgb.shape[1])
    swap = match_flipped(lms, f_lms, cfg.flip_max_disagreement)
    if swap is None:
        return lms, world
    sides = list(BLAZEPOSE_MIRROR) if swap else list(range(len(lms)))
    if world is not None and f_world is not None:
        world = (world + unmirror(f_world, None)[sides]) / 2
    return (lms + f_lms[sides]) / 2, world


def detect_hands(rgb: np.ndarray, blazepose: np.ndarray, cfg: PoseConfig) -> dict[str, np.ndarray | None]:
    """Hands (21, 3) [x, y, conf] assigned to the nearest body wrist, or None."""
    h, w = rgb.shape[:2]
    res = mpm.hands_model(cfg.min_hand_confidence).process(rgb)
    out: dict[str, np.ndarray | None] = {"left": None, "right": None}
    if not res.multi_hand_landmarks:
        return out
    diag = float(np.hypot(w, h))
    candidates = []
    for hand_idx, (lms, handed) in enumerate(zip(res.multi_hand_landmarks, res.multi_handedness)):
        score = handed.classification[0].score
        pts = np.array([[p.x * w, p.y * h, score] for p in lms.landmark])
        inside = (pts[:, 0] >= 0) & (pts[:, 0] < w) & (pts[:, 1] >= 0) & (pts[:, 1] < h)
        pts[~inside] = 0.0
        for side, idx in BLAZEPOSE_WRIST.items():
            d = float(np.hypot(*(pts[0, :2] - blazepose[idx, :2]))) / diag
            candidates.append((d, side, hand_idx, pts))
    used = set()
    for d, side, hand_idx, pts in sorted(candidates, key=lambda c: c[0]):
        if out[side] is None and hand_idx not in used and d <= cfg.hand_wrist_max_dist:
            out[side] = pts
            used.add(hand_idx)
    return out


def detect_face(rgb: np.ndarray, body: np.ndarray, cfg: PoseConfig) -> dict | None:
    """The most confident face (BlazeFace, full range) whose box, grown by half, holds a head
    keypoint of `body` (18, 3): {"score", "box": [x0, y0, x1, y1] px, "direction": its facing in
    the frame of the ray through the box (or None), with `face_mesh`}; None when no face shows."""
    if cfg.face_confidence >= 1.0:
        return None
    h, w = rgb.shape[:2]
    head = body[list(HEAD_KEYPOINTS)]
    head = head[head[:, 2] > 0, :2]
    best = None
    for d in mpm.face_model(cfg.face_confidence).process(rgb).detections or []:
        b = d.location_data.relative_bounding_box
        x0, y0, bw, bh = b.xmin * w, b.ymin * h, b.width * w, b.height * h
        near = (np.abs(head - [x0 + bw / 2, y0 + bh / 2]) <= 0.75 * np.array([bw, bh])).all(1)
        score = float(d.score[0])
        if near.any() and (best is None or score > best["score"]):
            best = {"score": round(score, 3), "box": [round(v, 1) for v in (x0, y0, x0 + bw, y0 + bh)]}
    if best is not None and cfg.face_mesh:
        best["direction"] = face_direction(rgb, best["box"])
    return best


def estimate_pose(rgb: np.ndarray, cfg: PoseConfig) -> dict:
    """Keypoints record of one photo (the JSON format of the conventions)."""
    h, w = rgb.shape[:2]
    blaze, world = detect_body(rgb, cfg)
    body = blazepose_to_openpose(blaze, w, h, cfg.min_visibility)
    if int((body[:, 2] > 0).sum()) < cfg.min_keypoints:
        raise Rejected(f"fewer than {cfg.min_keypoints} body joints visible")
    hands = detect_hands(rgb, blaze, cfg) if cfg.hands else {"left": None, "right": None}
    return {
        "width": w,
        "height": h,
        "body": body.round(3).tolist(),
        "hands": {k: None if v is None else v.round(3).tolist() for k, v in hands.items()},
        "face": detect_face(rgb, body, cfg),
        "blazepose": blaze.round(4).tolist(),
        "world_landmarks": None if world is None else world.round(5).tolist(),
    }


def record_arrays(record: dict) -> tuple[np.ndarray, tuple[np.ndarray | None, np.ndarray | None]]:
    body = np.asarray(record["body"], dtype=np.float64).reshape(NUM_KEYPOINTS, 3)
    hands = tuple(
        None if record["hands"].get(s) is None else np.asarray(record["hands"][s]).reshape(HAND_NUM_KEYPOINTS, 3)
        for s in ("left", "right")
    )
    return body, hands


def world_keypoints(record: dict) -> np.ndarray | None:
    """The record's BlazePose world landmarks as (18, 3) OpenPose-ordered points in metres, in the
    camera's axes (x right, y down, z away), hip-centred; None when the record has none."""
    world = record.get("world_landmarks")
    if world is None:
        return None
    return openpose_order(np.asarray(world, dtype=np.float64).reshape(33, 4))[:, :3]


def pose_map(record: dict) -> np.ndarray:
    body, hands = record_arrays(record)
    return draw_skeleton(body, record["height"], record["width"], hands=hands)
