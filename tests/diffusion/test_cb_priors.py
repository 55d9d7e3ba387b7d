"""CPPL prior sets: generated from skeleton maps with class prompts, cached per class and setting."""

import json

import cv2
import numpy as np

from pfavatar.diffusion import skeletons
from pfavatar.diffusion.backends import DiffusionConfig
from pfavatar.diffusion.priors import PriorsConfig, generate_priors, prior_set_name, prompt_for
from pfavatar.pose.openpose import palette

from cb_support import RES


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
    cfg = PriorsConfig(num_images=2, resolution=RES, steps=2, batch_size=2, seed=3)
    generate_priors(cfg, backend, "man", True, tmp_path / "a")
    generate_priors(cfg, backend, "man", True, tmp_path / "b")
    for name in ("images/00000.png", "images/00001.png", "poses/00001.png"):
        assert np.array_equal(cv2.imread(str(tmp_path / "a" / name)), cv2.imread(str(tmp_path / "b" / name)))


def test_prior_set_name_is_per_class_and_setting():
    b, c = DiffusionConfig(), PriorsConfig()
    name = prior_set_name(c, b, "woman", True)
    assert name.startswith("woman_") and name == prior_set_name(PriorsConfig(), DiffusionConfig(), "woman", True)
    assert name != prior_set_name(c, b, "man", True)
    assert name != prior_set_name(PriorsConfig(num_images=10), b, "woman", True)
    assert name != prior_set_name(c, b, "woman", False)
    assert name != prior_set_name(c, DiffusionConfig(base_model="tiny"), "woman", True)
    assert name == prior_set_name(c, DiffusionConfig(device="cpu"), "woman", True)  # device: same images


def test_prompt_for_view_phrase():
    t = "a photo of a {class_word}, {view}, full body"
    assert prompt_for(t, "woman", "side") == "a photo of a woman, side view, full body"
    assert prompt_for(t, "woman", "") == "a photo of a woman, full body"


def test_random_skeletons_deterministic_and_in_convention():
    a = skeletons.random_skeletons(6, 64, seed=5)
    b = skeletons.random_skeletons(6, 64, seed=5)
    assert all(np.array_equal(x[0], y[0]) for x, y in zip(a, b))
    assert not np.array_equal(a[0][0], skeletons.random_skeletons(1, 64, seed=6)[0][0])
    colours = palette(with_hands=False)
    for img, _ in a:
        assert img.any()
        assert {tuple(int(v) for v in c) for c in img.reshape(-1, 3)} <= colours  # drawn by draw_skeleton


def test_back_view_hides_the_face():
    cam_back = skeletons.Camera.orbit(180, 0, 3.0, 40, 128, 128, target=skeletons.TARGET)
    cam_front = skeletons.Camera.orbit(0, 0, 3.0, 40, 128, 128, target=skeletons.TARGET)
    back = skeletons.keypoints_2d(skeletons.STAND, cam_back)
    front = skeletons.keypoints_2d(skeletons.STAND, cam_front)
    assert (front[[0, 14, 15], 2] > 0).all() and (back[[0, 14, 15], 2] == 0).all()
    # seen from the front, the body's right shoulder (index 2) is on the image left
    assert front[2, 0] < front[5, 0] and back[2, 0] > back[5, 0]
