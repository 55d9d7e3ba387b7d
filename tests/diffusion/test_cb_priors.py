"""CPPL prior sets: generated from skeleton maps with class prompts, cached per class and setting;
the skeletons (priors and sample grid) are the body model's."""

import json
from dataclasses import replace

import cv2
import numpy as np

from pfavatar.io.images import read_png
import pytest

from pfavatar.body.config import BodyConfig
from pfavatar.body.skeleton import project_keypoints, skeleton_map
from pfavatar.diffusion import skeletons
from pfavatar.diffusion.backends import DiffusionConfig
from pfavatar.diffusion.priors import PriorsConfig, generate_priors, prior_set_name, prompt_for
from pfavatar.errors import InputError
from pfavatar.pose.openpose import palette

from cb_support import RES, write_pose_folder


def test_prior_set_contents(prior_dir):
    index = json.loads((prior_dir / "index.json").read_text())
    assert len(index["items"]) == 4 and index["pose_conditioning"] is True
    for item in index["items"]:
        img = cv2.imread(str(prior_dir / item["image"]))
        pose = cv2.imread(str(prior_dir / item["pose_map"]))
        assert img.shape == pose.shape == (RES, RES, 3)
        assert "woman" in item["prompt"] and "sks" not in item["prompt"]
        assert item["view"] in ("front", "side", "back") and f"{item['view']} view" in item["prompt"]
    assert (prior_dir / "contact_sheet.png").exists()


def test_priors_deterministic(backend, tmp_path):
    cfg = PriorsConfig(num_images=2, resolution=RES, steps=2, batch_size=2, seed=3, poses=str(write_pose_folder(tmp_path / "p", 2)))
    generate_priors(cfg, backend, "man", True, tmp_path / "a")
    generate_priors(cfg, backend, "man", True, tmp_path / "b")
    for name in ("images/00000.png", "images/00001.png", "poses/00001.png"):
        a, b = read_png(tmp_path / "a" / name), read_png(tmp_path / "b" / name)  # raises when not written
        assert a.shape == (RES, RES, 3) and a.std() > 0 and np.array_equal(a, b)
    assert not np.array_equal(read_png(tmp_path / "a" / "images/00000.png"), read_png(tmp_path / "a" / "images/00001.png"))


def test_prior_set_name_is_per_class_and_setting():
    b, c = DiffusionConfig(), PriorsConfig()
    name = prior_set_name(c, b, "woman", True)
    assert name.startswith("woman_") and name == prior_set_name(PriorsConfig(), DiffusionConfig(), "woman", True)
    assert name != prior_set_name(c, b, "man", True)
    assert name != prior_set_name(PriorsConfig(num_images=10), b, "woman", True)
    assert name != prior_set_name(c, b, "woman", False)
    assert name != prior_set_name(c, DiffusionConfig(base_model="tiny"), "woman", True)
    assert name == prior_set_name(c, DiffusionConfig(device="cpu"), "woman", True)  # device: same images
    # the body settings shape the skeletons of `poses: body`, and only those
    assert name != prior_set_name(c, b, "woman", True, BodyConfig(prior_pose_scale=0.5))
    assert name != prior_set_name(c, b, "woman", True, BodyConfig(shape={"height": 0.9}))
    own = replace(c, poses="my_poses")
    assert prior_set_name(own, b, "woman", True) == prior_set_name(own, b, "woman", True, BodyConfig(prior_pose_scale=0.5))


def test_body_poses_need_the_body_models_folder(backend, tmp_path):
    with pytest.raises(InputError, match=r"prior_poses/3_64_7"):
        generate_priors(PriorsConfig(num_images=3, resolution=64, seed=7), backend, "woman", True, tmp_path / "o")
    with pytest.raises(ValueError, match="64"):
        PriorsConfig(resolution=32)  # smaller than rule prior_poses draws
    PriorsConfig(resolution=32, poses="own_folder")  # a user's folder is resized


def test_prompt_for_view_phrase():
    t = "a photo of a {class_word}, {view}, full body"
    assert prompt_for(t, "woman", "side") == "a photo of a woman, side view, full body"
    assert prompt_for(t, "woman", "") == "a photo of a woman, full body"


def test_folder_skeletons_letterbox_and_sidecar_views(tmp_path):
    img = np.zeros((40, 20, 3), np.uint8)
    img[:, :] = (255, 0, 0)
    cv2.imwrite(str(tmp_path / "a.png"), img)
    (tmp_path / "a.json").write_text(json.dumps({"view": "back"}))
    cv2.imwrite(str(tmp_path / "b.png"), img)
    (got_a, view_a), (got_b, view_b) = skeletons.folder_skeletons(tmp_path, 20)
    assert view_a == "back" and view_b == ""
    assert got_a.shape == (20, 20, 3) and got_a[:, 5:15].any() and not got_a[:, :5].any()  # not stretched
    with pytest.raises(InputError, match="no skeleton PNGs"):
        skeletons.folder_skeletons(tmp_path / "empty", 20)


def test_grid_skeletons_are_the_body_models():
    body = skeletons.body_for()
    assert skeletons.body_for() is body  # one body per process
    size = 96
    grid = dict(skeletons.grid_skeletons(size, ("front", "side", "back", "apose")))
    colours = palette(with_hands=True)
    kp = {}
    for name, img in grid.items():
        camera, posed = skeletons.grid_view(body, name, size)
        assert np.array_equal(img, skeleton_map(body, camera, posed)[0])  # the body's skeleton, drawn once
        assert img.any() and {tuple(int(v) for v in c) for c in img.reshape(-1, 3)} <= colours | {(0, 0, 0)}
        kp[name] = project_keypoints(body, camera, posed).body
    front, back, apose = kp["front"], kp["back"], kp["apose"]
    assert (front[[0, 14, 15], 2] > 0).all() and (back[[0, 14, 15], 2] == 0).all()  # culled from behind
    assert front[2, 0] < front[5, 0] and back[2, 0] > back[5, 0]  # the body's right is on the image left from the front
    for sh, wr in ((2, 4), (5, 7)):  # canonical A-pose: arms ~45 degrees below horizontal
        dx, dy = abs(apose[wr, 0] - apose[sh, 0]), apose[wr, 1] - apose[sh, 1]
        assert dy > 0 and 0.6 < dy / dx < 1.6
    assert not np.array_equal(grid["front"], grid["apose"])  # a walk pose, not the A-pose
