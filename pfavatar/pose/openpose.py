"""The OpenPose-18 format and its ControlNet drawing convention (one function for 2D and 3D).

Keypoints are float arrays of shape (18, 3): pixel x, pixel y, confidence. A joint with
confidence <= 0 (or non-finite coordinates) is missing and is not drawn. Hands are (21, 3) in
the OpenPose hand layout. `draw_skeleton` is the only drawing function: photo pose maps
(stage 1) and skeletons of the canonical body seen from a sampled camera (stage 2) both use
it, so ControlBooth is trained on exactly what BoothAvatar conditions on.
"""

from __future__ import annotations

import colorsys
import math

import cv2
import numpy as np

NAMES = (
    "nose", "neck", "r_shoulder", "r_elbow", "r_wrist", "l_shoulder", "l_elbow", "l_wrist",
    "r_hip", "r_knee", "r_ankle", "l_hip", "l_knee", "l_ankle", "r_eye", "l_eye", "r_ear", "l_ear",
)
NUM_KEYPOINTS = 18
HIPS = (8, 11)  # right and left hip
LIMBS = (
    (1, 2), (1, 5), (2, 3), (3, 4), (5, 6), (6, 7), (1, 8), (8, 9), (9, 10),
    (1, 11), (11, 12), (12, 13), (1, 0), (0, 14), (14, 16), (0, 15), (15, 17),
)
COLORS = (
    (255, 0, 0), (255, 85, 0), (255, 170, 0), (255, 255, 0), (170, 255, 0), (85, 255, 0),
    (0, 255, 0), (0, 255, 85), (0, 255, 170), (0, 255, 255), (0, 170, 255), (0, 85, 255),
    (0, 0, 255), (85, 0, 255), (170, 0, 255), (255, 0, 255), (255, 0, 170), (255, 0, 85),
)
# Left/right swap used when an image is mirrored.
FLIP_PERMUTATION = (0, 1, 5, 6, 7, 2, 3, 4, 11, 12, 13, 8, 9, 10, 15, 14, 17, 16)

HAND_NUM_KEYPOINTS = 21
HAND_EDGES = (
    (0, 1), (1, 2), (2, 3), (3, 4), (0, 5), (5, 6), (6, 7), (7, 8), (0, 9), (9, 10),
    (10, 11), (11, 12), (0, 13), (13, 14), (14, 15), (15, 16), (0, 17), (17, 18), (18, 19),
    (19, 20),
)
HAND_EDGE_COLORS = tuple(
    tuple(int(255 * c) for c in colorsys.hsv_to_rgb(i / len(HAND_EDGES), 1.0, 1.0))
    for i in range(len(HAND_EDGES))
)
HAND_POINT_COLOR = (0, 0, 255)

STICK_WIDTH_512 = 4
JOINT_RADIUS_512 = 4
HAND_LINE_WIDTH_512 = 2
HAND_POINT_RADIUS_512 = 4


def visible(kp: np.ndarray) -> np.ndarray:
    """Boolean mask of joints that are present (confidence > 0, finite coordinates)."""
    kp = np.asarray(kp, dtype=np.float64)
    return (kp[:, 2] > 0) & np.isfinite(kp[:, 0]) & np.isfinite(kp[:, 1])


def _scale(height: int, width: int) -> float:
    return max(height, width) / 512.0


def draw_skeleton(
    keypoints: np.ndarray,
    height: int,
    width: int,
    hands: tuple[np.ndarray | None, np.ndarray | None] | None = None,
    canvas: np.ndarray | None = None,
) -> np.ndarray:
    """Draw an OpenPose-18 skeleton (and optional left/right hands) as an RGB uint8 image.

    Black canvas; limbs as filled ellipses in 0.6 x limb colour, then joints as filled
    circles in full keypoint colour; widths scale with max(height, width) / 512.
    """
    if canvas is None:
        canvas = np.zeros((height, width, 3), dtype=np.uint8)
    kp = np.asarray(keypoints, dtype=np.float64)
    if kp.shape != (NUM_KEYPOINTS, 3):
        raise ValueError(f"keypoints must have shape (18, 3), got {kp.shape}")
    s = _scale(height, width)
    stick = max(1, int(round(STICK_WIDTH_512 * s)))
    radius = max(1, int(round(JOINT_RADIUS_512 * s)))
    ok = visible(kp)
    for i, (a, b) in enumerate(LIMBS):
        if not (ok[a] and ok[b]):
            continue
        (xa, ya), (xb, yb) = kp[a, :2], kp[b, :2]
        mx, my = (xa + xb) / 2, (ya + yb) / 2
        length = math.hypot(xa - xb, ya - yb)
        angle = math.degrees(math.atan2(ya - yb, xa - xb))
        poly = cv2.ellipse2Poly(
            (int(round(mx)), int(round(my))), (int(round(length / 2)), stick), int(round(angle)), 0, 360, 1
        )
        cv2.fillConvexPoly(canvas, poly, [int(c * 0.6) for c in COLORS[i]])
    for j in range(NUM_KEYPOINTS):
        if ok[j]:
            x, y = kp[j, :2]
            cv2.circle(canvas, (int(round(x)), int(round(y))), radius, COLORS[j], thickness=-1)
    for hand in hands or ():
        if hand is not None:
            _draw_hand(canvas, np.asarray(hand, dtype=np.float64), s)
    return canvas


def _draw_hand(canvas: np.ndarray, hand: np.ndarray, s: float) -> None:
    if hand.shape != (HAND_NUM_KEYPOINTS, 3):
        raise ValueError(f"hand keypoints must have shape (21, 3), got {hand.shape}")
    ok = visible(hand)
    width = max(1, int(round(HAND_LINE_WIDTH_512 * s)))
    radius = max(1, int(round(HAND_POINT_RADIUS_512 * s)))
    for i, (a, b) in enumerate(HAND_EDGES):
        if ok[a] and ok[b]:
            pa = tuple(int(round(v)) for v in hand[a, :2])
            pb = tuple(int(round(v)) for v in hand[b, :2])
            cv2.line(canvas, pa, pb, HAND_EDGE_COLORS[i], thickness=width)
    for j in range(HAND_NUM_KEYPOINTS):
        if ok[j]:
            cv2.circle(canvas, tuple(int(round(v)) for v in hand[j, :2]), radius, HAND_POINT_COLOR, -1)


def palette(with_hands: bool = True) -> set[tuple[int, int, int]]:
    """Every colour the convention can put on the canvas (plus black)."""
    colours = {(0, 0, 0)} | set(COLORS) | {tuple(int(c * 0.6) for c in col) for col in COLORS[: len(LIMBS)]}
    if with_hands:
        colours |= set(HAND_EDGE_COLORS) | {HAND_POINT_COLOR}
    return colours
