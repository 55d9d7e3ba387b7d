import json

import cv2
import numpy as np
import pytest

from pfavatar.body.camera import Camera
from pfavatar.body.raster import rasterize
from pfavatar.config import from_dict
from pfavatar.errors import ConfigError
from pfavatar.synth.generator import load_body, photo_pose
from pfavatar.synth.config import SynthConfig

SMALL = SynthConfig(n_photos=3, width=96, height=128, gt_size=96, texture_size=256, supersample=1, occluder_probability=0.5)


@pytest.fixture(scope="module")
def album(make_album):
    return make_album(SMALL, "tiny")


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
    from pfavatar.synth.generator import generate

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


def test_shape_and_pattern_overrides_change_nothing_else():
    from pfavatar.synth.generator import sample_subject

    base_shape, base_look, _ = sample_subject(np.random.default_rng(7), SynthConfig())
    shape, look, _ = sample_subject(np.random.default_rng(7), SynthConfig(shape={"height": 0.9}, pattern="dots"))
    assert shape == {**base_shape, "height": 0.9}
    assert look.top.pattern == look.bottom.pattern == "dots"
    assert (look.top.colour, look.shoes, look.skin, look.hem) == (base_look.top.colour, base_look.shoes, base_look.skin, base_look.hem)
    with pytest.raises(ValueError, match="gender has its own option"):
        SynthConfig(shape={"gender": 0.3})
    with pytest.raises(ConfigError, match=r"synth.shape.age: 1.5 is above the maximum 1"):
        from_dict(SynthConfig, {"shape": {"age": 1.5}}, prefix="synth")


def test_ground_truth_fit_format(album):
    from pfavatar.synth.generator import ground_truth_fit

    fit = ground_truth_fit(album, ["img_0002"])
    assert fit["source"] == "ground_truth" and fit["body"] == json.loads((album / "gt" / "subject.json").read_text())["body"]
    (photo,) = fit["photos"]
    assert photo["id"] == "img_0002" and photo["fitted"] and photo["used"] and (photo["width"], photo["height"]) == (96, 128)
    body = load_body(album)
    pose, cam = photo_pose(album, body)["img_0002"]
    assert Camera.from_json(photo["camera"]).w2c.tolist() == cam.w2c.tolist()
    assert photo["pose"] == pose.to_json(body.joint_names)
    with pytest.raises(ValueError, match="not in the synthetic album"):
        ground_truth_fit(album, ["img_0009"])
