"""Which way a detected face points: MediaPipe Face Mesh on a crop around its BlazeFace box.

The body fit's keypoints hardly see the head's turn in a close-up or a profile (BlazePose draws
a frontal face on a profile), while the face mesh's landmarks do: on synthetic albums its
direction was within 5-15 degrees of the true head's in close-ups, upper-body and knees-up
photos, profiles up to about 70 degrees included. The full photo leaves small and turned faces
to the mesh's own short-range detector, which misses them; a crop of twice the box does not.

The direction is a unit vector in the frame of the ray through the box's centre (x right, y
down, z along the ray): a face looking into the lens points to (0, 0, -1) wherever it is in
the photo. Its axes: the eyes' outer corners (x) and forehead to chin (y)."""

from __future__ import annotations

import cv2
import numpy as np

from pfavatar.preprocess import mediapipe_models as mpm

CROP = 256  # px of the square crop the mesh sees
GROW = 2.0  # the crop's side, x the face box's longer side
EYE_OUTER = (33, 263)  # Face Mesh landmarks: the right and left eyes' outer corners (image left to right on a frontal face)
FOREHEAD, CHIN = 10, 152


def face_direction(rgb: np.ndarray, box: list[float]) -> list[float] | None:
    """The direction (3,) the face in `box` (x0, y0, x1, y1 px) of photo `rgb` points to, in its
    ray's frame; None when the mesh finds no face there."""
    x0, y0, x1, y1 = box
    cx, cy, side = (x0 + x1) / 2, (y0 + y1) / 2, GROW * max(x1 - x0, y1 - y0, 1.0)
    s = CROP / side
    M = np.array([[s, 0.0, CROP / 2 - cx * s], [0.0, s, CROP / 2 - cy * s]])
    crop = cv2.warpAffine(np.ascontiguousarray(rgb), M, (CROP, CROP), borderMode=cv2.BORDER_REPLICATE)
    found = mpm.face_mesh_model().process(crop).multi_face_landmarks
    if not found:
        return None
    L = np.array([[p.x, p.y, p.z] for p in found[0].landmark]) * CROP  # z shares x's scale
    return landmark_direction(L)


def landmark_direction(L: np.ndarray) -> list[float]:
    """The facing (3,) of Face Mesh landmarks (468+, 3), x right, y down, z away: the normal of
    the eye line and the forehead-chin line, on the nose's side."""
    x = L[EYE_OUTER[1]] - L[EYE_OUTER[0]]
    x /= np.linalg.norm(x)
    y = L[CHIN] - L[FOREHEAD]
    y -= x * (y @ x)
    y /= np.linalg.norm(y)
    front = np.cross(y, x)
    return [round(float(v), 4) for v in (front if front[2] < 0 else -front)]
