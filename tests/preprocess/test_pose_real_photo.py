"""The pose stage on a real photograph (scikit-image's astronaut), whole and truncated."""

import numpy as np
import pytest

from pfavatar.pose.openpose import palette
from pfavatar.preprocess.pose import PoseConfig, detect_face, estimate_pose, pose_map
from pfavatar.preprocess.segment import Rejected

# Hand-annotated on the 512 x 512 photo (pixels): nose tip; shoulder joints under the suit.
NOSE = (222, 124)
R_SHOULDER = (115, 240)  # the person's right, image left
L_SHOULDER = (315, 250)


def test_nose_and_shoulders_found(astronaut):
    rec = estimate_pose(astronaut, PoseConfig())
    body = np.array(rec["body"])
    assert np.hypot(*(body[0, :2] - NOSE)) < 6, body[0]
    assert np.hypot(*(body[2, :2] - R_SHOULDER)) < 15, body[2]
    assert np.hypot(*(body[5, :2] - L_SHOULDER)) < 15, body[5]
    neck = (body[2, :2] + body[5, :2]) / 2
    assert np.allclose(body[1, :2], neck, atol=1.0)
    # Hips are under the bottom edge (truncated at the waist): omitted, not guessed.
    assert body[8, 2] == 0 and body[11, 2] == 0 and body[10, 2] == 0


def test_truncated_photo_omits_joints_outside_the_frame(astronaut):
    top = np.ascontiguousarray(astronaut[:200])  # cut just below the chin / collar
    rec = estimate_pose(top, PoseConfig(min_keypoints=1))
    body = np.array(rec["body"])
    visible = body[:, 2] > 0
    assert visible[0]
    assert (body[visible, 1] < 200).all() and (body[visible, 0] < 512).all()
    assert not visible[[3, 4, 6, 7, 8, 9, 10, 11, 12, 13]].any()


def test_pose_map_has_only_convention_colours(astronaut):
    img = pose_map(estimate_pose(astronaut, PoseConfig()))
    assert img.shape == (512, 512, 3)
    colours = {tuple(c) for c in img.reshape(-1, 3)}
    assert len(colours) > 5 and colours <= palette()


def test_no_person_is_rejected():
    blank = np.full((300, 200, 3), 180, np.uint8)
    with pytest.raises(Rejected, match="no person"):
        estimate_pose(blank, PoseConfig())


def test_the_face_is_found_over_the_head_and_only_there(astronaut):
    rec = estimate_pose(astronaut, PoseConfig())
    face = rec["face"]
    assert face is not None and face["score"] >= PoseConfig().face_confidence
    x0, y0, x1, y1 = face["box"]
    assert x0 < NOSE[0] < x1 and y0 < NOSE[1] < y1, face
    body = np.array(rec["body"])
    hidden = astronaut.copy()
    hidden[int(y0) - 10:int(y1) + 10, int(x0) - 10:int(x1) + 10] = (60, 40, 30)  # the back of a head shows no face
    assert detect_face(hidden, body, PoseConfig()) is None
    elsewhere = body.copy()
    elsewhere[[0, 14, 15, 16, 17], 1] += 300  # a face that is not this person's head (a poster, a passer-by)
    assert detect_face(astronaut, elsewhere, PoseConfig()) is None
    assert detect_face(astronaut, body, PoseConfig(face_confidence=1.0)) is None  # detection off
