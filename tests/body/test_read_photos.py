"""The body fit reads each photo's detected face (absent, or not confirmed by Face Mesh = not seen) and the detector's 3D
keypoints (absent = none) from its keypoint file; a malformed one names the file."""

import json

import cv2
import numpy as np
import pytest

from pfavatar.entry.bodyfit import read_photos
from pfavatar.errors import InputError
from pfavatar.preprocess.pose import OPENPOSE_FROM_BLAZEPOSE


def album(tmp_path, extra):
    folder = tmp_path / "prep" / "subject"  # where the prep stage keeps a subject's files
    folder.mkdir(parents=True)
    samples = []
    for i, face in enumerate(({"score": 0.9, "box": [1, 1, 5, 5]}, None, "absent")):
        record = {"width": 8, "height": 8, "body": np.zeros((18, 3)).tolist(), "hands": {"left": None, "right": None}}
        if face != "absent":
            record["face"] = face
        record.update(extra[i])
        (folder / f"k{i}.json").write_text(json.dumps(record))
        cv2.imwrite(str(folder / f"m{i}.png"), np.full((8, 8), 255, np.uint8))
        cv2.imwrite(str(folder / f"i{i}.png"), np.zeros((8, 8, 3), np.uint8))
        samples.append({"id": f"p{i}", "kind": "photo", "keypoints": f"prep/subject/k{i}.json", "mask": f"prep/subject/m{i}.png", "image": f"prep/subject/i{i}.png",
                        "width": 8, "height": 8})
    return {"samples": samples}


def test_the_face_and_world_records_reach_the_fit(tmp_path):
    world = np.zeros((33, 4))
    world[:, 0] = np.arange(33)  # BlazePose index as x
    world[11, 1], world[12, 1] = -0.4, -0.2  # shoulders' height
    photos = read_photos(album(tmp_path, [{"world_landmarks": world.tolist()}, {"world_landmarks": None}, {}]), tmp_path)
    assert [p.face_seen for p in photos] == [True, False, False]
    assert photos[0].face_box == (1.0, 1.0, 5.0, 5.0) and photos[1].face_box is None and photos[2].face_box is None
    w = photos[0].world
    assert w.shape == (18, 3) and all(w[op, 0] == bp for op, bp in OPENPOSE_FROM_BLAZEPOSE.items())
    assert np.allclose(w[1], [11.5, -0.3, 0.0])  # the neck: the shoulders' midpoint
    assert photos[1].world is None and photos[2].world is None


@pytest.mark.parametrize("bad", [{"world_landmarks": [[0.0, 1.0]]}, {"face": {"score": 0.9, "box": [1, 2]}}])
def test_a_malformed_record_names_its_file(tmp_path, bad):
    with pytest.raises(InputError, match="k0.json"):
        read_photos(album(tmp_path, [bad, {}, {}]), tmp_path)


def test_a_face_that_face_mesh_could_not_find_is_not_seen(tmp_path):
    """BlazeFace's detections that Face Mesh, run on them, could not confirm were of turned heads
    (and once of a back view): they do not rule out the facing-away hypotheses. Without the mesh
    (no direction recorded at all) the detection alone counts."""
    box = [1, 1, 5, 5]
    faces = [{"face": {"score": 0.7, "box": box, "direction": None}},
             {"face": {"score": 0.9, "box": box, "direction": [0.0, 0.0, -1.0]}},
             {"face": {"score": 0.9, "box": box}}]
    photos = read_photos(album(tmp_path, faces), tmp_path)
    assert [p.face_seen for p in photos] == [False, True, True]
    assert all(p.face_box == (1.0, 1.0, 5.0, 5.0) for p in photos)  # the box still measures a close-up's face
    assert photos[0].face_direction is None and np.allclose(photos[1].face_direction, [0, 0, -1])
