"""A fit with one part of the truth: the placement hybrid has the truth's orientation and the
fit's articulation, the articulation hybrid the other way round; unfitted photos stay unfitted."""

import math

import numpy as np
import pytest
import torch

from pfavatar.body.album_fit import AlbumFit
from pfavatar.body.anny_model import AnnyModel
from pfavatar.body.kinematics import rotvec_to_matrix
from pfavatar.evaluate.fit_accuracy import fit_accuracy
from pfavatar.synth.config import SynthConfig
from pfavatar.synth.generator import ground_truth_fit
from pfavatar.synth.truth_parts import with_truth

SMALL = SynthConfig(n_photos=3, width=96, height=128, gt_size=64, texture_size=128, supersample=1,
                    occluder_probability=0.0, framing=(1.0, 0.0, 0.0, 0.0))
IDS = ["img_0001", "img_0002", "img_0003"]


@pytest.fixture(scope="module")
def album(make_album):
    return make_album(SMALL, "tp")


@pytest.fixture(scope="module")
def wrong_fit(album):
    """The truth with photo 1's forearm bent 50 degrees, its body turned 20 degrees and moved 5 cm
    (its pelvis no longer the true one), its camera turned 15 degrees about the vertical and moved
    10 cm; photo 3 left unfitted."""
    rec = ground_truth_fit(album, IDS)
    p = rec["photos"][0]
    arm = p["pose"]["rotvecs"]
    arm["lowerarm01.L"] = (np.array(arm.get("lowerarm01.L", [0.0, 0.0, 0.0])) + [0.0, 0.0, math.radians(50)]).tolist()
    arm["root"] = (np.array(arm.get("root", [0.0, 0.0, 0.0])) + [0.0, math.radians(20), 0.0]).tolist()
    p["pose"]["translation"] = (np.array(p["pose"]["translation"]) + [0.05, 0.0, 0.0]).tolist()
    w2c = np.array(p["camera"]["w2c"])
    turn = np.eye(4)
    turn[:3, :3] = rotvec_to_matrix(torch.tensor([0.0, math.radians(15), 0.0])).numpy()
    turn[0, 3] = 0.1
    p["camera"]["w2c"] = (w2c @ turn).tolist()
    rec["photos"][2] = {"id": "img_0003", "width": 96, "height": 128, "fitted": False, "used": False, "reason": "too few keypoints"}
    return AlbumFit.from_json(rec, AnnyModel())


def rows(fit, album):
    return {r["id"]: r for r in fit_accuracy(fit.to_json(), album)["photos"]}


def pelvis_in_camera(fit, n: int) -> np.ndarray:
    """Photo n's pelvis frame (4, 4) in its camera's frame: the placement."""
    p, body = fit.photos[n], fit.body
    T = body.pose(p.pose).transforms[body.joint_index("pelvis")].double()
    return (p.camera.w2c.double() @ T).numpy()


def test_the_wrong_fit_is_wrong_in_both_parts(wrong_fit, album):
    r = rows(wrong_fit, album)["img_0001"]
    assert r["pa_mpjpe_mm"] > 5.0 and r["rotation_error_deg"] > 10.0


def test_true_placement_keeps_the_fitted_articulation(wrong_fit, album):
    hybrid = with_truth(wrong_fit, album, "ground_truth_placement")
    r, before = rows(hybrid, album), rows(wrong_fit, album)
    assert r["img_0001"]["rotation_error_deg"] < 0.1
    assert abs(r["img_0001"]["pa_mpjpe_mm"] - before["img_0001"]["pa_mpjpe_mm"]) < 0.5
    truth = AlbumFit.from_json(ground_truth_fit(album, IDS), AnnyModel())
    assert np.allclose(pelvis_in_camera(hybrid, 0), pelvis_in_camera(truth, 0), atol=1e-4)  # where the true pelvis is
    assert not np.allclose(pelvis_in_camera(wrong_fit, 0), pelvis_in_camera(truth, 0), atol=1e-2)
    assert r["img_0002"]["rotation_error_deg"] < 0.1 and r["img_0002"]["pa_mpjpe_mm"] < 0.5  # a right photo stays right
    assert hybrid.source == "ground_truth_placement" and hybrid.photos[2].pose is None and not hybrid.photos[2].used


def test_true_articulation_keeps_the_fitted_placement(wrong_fit, album):
    hybrid = with_truth(wrong_fit, album, "ground_truth_articulation")
    r, before = rows(hybrid, album), rows(wrong_fit, album)
    assert r["img_0001"]["pa_mpjpe_mm"] < 0.5
    assert abs(r["img_0001"]["rotation_error_deg"] - before["img_0001"]["rotation_error_deg"]) < 0.1
    assert np.allclose(pelvis_in_camera(hybrid, 0), pelvis_in_camera(wrong_fit, 0), atol=1e-4)  # where the fitted pelvis is
    assert hybrid.photos[2].pose is None


def test_an_unknown_part_is_an_error(wrong_fit, album):
    with pytest.raises(ValueError, match="unknown part"):
        with_truth(wrong_fit, album, "ground_truth_shape")
