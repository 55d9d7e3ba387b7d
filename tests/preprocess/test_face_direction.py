"""Which way a detected face points (Face Mesh on a crop of its box), on a real portrait and on
synthetic close-ups whose heads' true directions are known."""

import json

import cv2
import numpy as np

from pfavatar.body.anny_model import AnnyModel
from pfavatar.body.fit import FACE_FRONT
from pfavatar.body.fit_terms import ray_frame_to_camera
from pfavatar.body.model import CanonicalPose, Pose
from pfavatar.preprocess.face_direction import face_direction
from pfavatar.preprocess.pose import PoseConfig, estimate_pose
from pfavatar.preprocess.segment import Rejected
from pfavatar.synth.config import SynthConfig

CLOSE_UPS = SynthConfig(n_photos=6, framing=[0.0, 0.0, 0.3, 0.7], views=[0.7, 0.3, 0.0], occluder_probability=0.0,
                        texture_size=256, supersample=1, gt_size=64)


def angle_deg(a, b) -> float:
    a, b = np.asarray(a) / np.linalg.norm(a), np.asarray(b) / np.linalg.norm(b)
    return float(np.degrees(np.arccos(np.clip(a @ b, -1, 1))))


def test_a_portrait_faces_the_lens_and_a_blank_crop_has_no_direction(astronaut):
    """A real photograph (turned faces are the synthetic test's: their truth is known)."""
    rec = estimate_pose(astronaut, PoseConfig())
    d = rec["face"]["direction"]
    assert d is not None and angle_deg(d, [0, 0, -1]) < 25, d  # she looks into the camera
    assert face_direction(np.full_like(astronaut, 128), rec["face"]["box"]) is None  # no face, no direction
    assert "direction" not in estimate_pose(astronaut, PoseConfig(face_mesh=False))["face"]


def test_the_direction_follows_the_true_head_on_synthetic_close_ups(make_album):
    album = make_album(CLOSE_UPS, "faces")
    gt = json.loads((album / "gt" / "photos.json").read_text())
    b = json.loads((album / "gt" / "subject.json").read_text())["body"]
    body = AnnyModel().build(b["shape"], CanonicalPose(**b["canonical"]))
    head = body.joint_index("head")
    errors = []
    for p in gt["photos"]:
        rgb = cv2.cvtColor(cv2.imread(str(album / p["image"])), cv2.COLOR_BGR2RGB)
        try:
            face = estimate_pose(rgb, PoseConfig())["face"]
        except Rejected:  # a close-up the body detector does not take
            continue
        G = body.transforms(Pose.from_json(p["pose"], body.joint_names))[head].double().numpy()
        w2c, K = np.asarray(p["camera"]["w2c"]), np.asarray(p["camera"]["K"])
        truth = w2c[:3, :3] @ G[:3, :3] @ FACE_FRONT
        if face is None or face.get("direction") is None:
            continue
        x0, y0, x1, y1 = face["box"]
        found = ray_frame_to_camera(face["direction"], ((x0 + x1) / 2, (y0 + y1) / 2), K[0, 0], (p["camera"]["width"], p["camera"]["height"]))
        errors.append((p["id"], p["view"], angle_deg(found, truth)))
    assert len(errors) >= 4, errors
    assert np.median([e[2] for e in errors]) < 8 and max(e[2] for e in errors) < 15, errors
