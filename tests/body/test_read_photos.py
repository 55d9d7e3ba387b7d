"""The body fit reads each photo's detected face from its keypoint file (absent = not seen)."""

import json

import cv2
import numpy as np

from pfavatar.entry.bodyfit import read_photos


def test_the_face_record_reaches_the_fit(tmp_path):
    folder = tmp_path / "prep" / "subject"  # where the prep stage keeps a subject's files
    folder.mkdir(parents=True)
    samples = []
    for i, face in enumerate(({"score": 0.9, "box": [1, 1, 5, 5]}, None, "absent")):
        record = {"width": 8, "height": 8, "body": np.zeros((18, 3)).tolist(), "hands": {"left": None, "right": None}}
        if face != "absent":
            record["face"] = face
        (folder / f"k{i}.json").write_text(json.dumps(record))
        cv2.imwrite(str(folder / f"m{i}.png"), np.full((8, 8), 255, np.uint8))
        cv2.imwrite(str(folder / f"i{i}.png"), np.zeros((8, 8, 3), np.uint8))
        samples.append({"id": f"p{i}", "kind": "photo", "keypoints": f"prep/subject/k{i}.json", "mask": f"prep/subject/m{i}.png", "image": f"prep/subject/i{i}.png",
                        "width": 8, "height": 8})
    photos = read_photos({"samples": samples}, tmp_path)
    assert [p.face_seen for p in photos] == [True, False, False]
