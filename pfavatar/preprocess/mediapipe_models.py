"""MediaPipe solutions with their bundled models (0.10.21 ships pose-full, hands, face
detection, face mesh and selfie segmentation in the wheel; the 'heavy' pose model is downloaded at run
time, so it is not offered). Created lazily and reused across photos."""

from __future__ import annotations

import functools
import os

os.environ.setdefault("GLOG_minloglevel", "2")
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")


@functools.lru_cache(maxsize=None)
def pose_model(min_detection_confidence: float, segmentation: bool):
    import mediapipe as mp

    return mp.solutions.pose.Pose(
        static_image_mode=True,
        model_complexity=1,
        enable_segmentation=segmentation,
        min_detection_confidence=min_detection_confidence,
    )


@functools.lru_cache(maxsize=None)
def selfie_model():
    import mediapipe as mp

    return mp.solutions.selfie_segmentation.SelfieSegmentation(model_selection=0)


@functools.lru_cache(maxsize=None)
def face_model(min_detection_confidence: float):
    import mediapipe as mp

    return mp.solutions.face_detection.FaceDetection(model_selection=1, min_detection_confidence=min_detection_confidence)


@functools.lru_cache(maxsize=None)
def hands_model(min_detection_confidence: float):
    import mediapipe as mp

    return mp.solutions.hands.Hands(
        static_image_mode=True, max_num_hands=2, model_complexity=1, min_detection_confidence=min_detection_confidence
    )


@functools.lru_cache(maxsize=None)
def face_mesh_model():
    import mediapipe as mp

    return mp.solutions.face_mesh.FaceMesh(static_image_mode=True, max_num_faces=1, min_detection_confidence=0.5)
