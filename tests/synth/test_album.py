import json

import cv2
import numpy as np
import pytest

from pfavatar.body.camera import Camera
from pfavatar.body.render import rasterize
from pfavatar.synth.album import load_body, photo_pose
from pfavatar.synth.config import SynthConfig

SMALL = SynthConfig(n_photos=3, width=96, height=128, gt_size=96, texture_size=256, supersample=1, occluder_probability=0.5)


@pytest.fixture(scope="module")
def album(tmp_path_factory):
    from pfavatar.synth.album import generate

    out = tmp_path_factory.mktemp("album") / "tiny"
    out.mkdir()
    generate(SMALL, "tiny", out)
    return out


def _mask(path):
    return cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) > 127


def _iou(a, b):
    return (a & b).sum() / max(1, (a | b).sum())


def test_layout(album):
    assert len(sorted((album / "images").glob("*.png"))) == 3
    for yaw in ("000", "090", "180", "270"):
        assert (album / "gt" / "views" / f"rgb_{yaw}.png").is_file()
        assert _mask(album / "gt" / "views" / f"mask_{yaw}.png").shape == (96, 96)
    subject = json.loads((album / "gt" / "subject.json").read_text())
    assert subject["body"]["model"] == "anny" and subject["class_word"] in ("woman", "man")
    kp = json.loads((album / "gt" / "keypoints" / "img_0001.json").read_text())
    assert len(kp["body"]) == 18 and kp["width"] == 96


def test_generator_is_deterministic(album, tmp_path):
    from pfavatar.synth.album import generate

    again = tmp_path / "tiny"
    again.mkdir()
    generate(SMALL, "tiny", again)
    for f in sorted(album.rglob("*.png")) + sorted(album.rglob("*.json")):
        assert f.read_bytes() == (again / f.relative_to(album)).read_bytes(), f
    other = tmp_path / "other"
    other.mkdir()
    generate(SMALL, "other", other)
    assert (other / "images" / "img_0001.png").read_bytes() != (album / "images" / "img_0001.png").read_bytes()


def test_gt_views_agree_with_body(album):
    body = load_body(album)
    cams = json.loads((album / "gt" / "views" / "cameras.json").read_text())["cameras"]
    for yaw, c in cams.items():
        frags = rasterize(Camera.from_json(c), body.vertices, body.faces)
        assert _iou(frags.mask.numpy(), _mask(album / "gt" / "views" / f"mask_{yaw}.png")) > 0.97, yaw


def test_recorded_poses_reproduce_photo_silhouettes(album):
    body = load_body(album)
    for pid, (pose, cam) in photo_pose(album, body).items():
        frags = rasterize(cam, body.pose(pose).vertices, body.faces)
        sil = _mask(album / "gt" / "silhouettes" / f"{pid}.png")
        assert _iou(frags.mask.numpy(), sil) > 0.95, pid
        visible = _mask(album / "gt" / "masks" / f"{pid}.png")
        assert (visible & ~sil).sum() == 0  # the visible person is inside the full silhouette
