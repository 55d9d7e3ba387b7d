"""fit_accuracy on a tiny synthetic album: the ground truth scores zero, known perturbations score what they should."""

import math

import numpy as np
import pytest
import torch

from pfavatar.body.kinematics import rotvec_to_matrix
from pfavatar.evaluate.fit_accuracy import fit_accuracy, obliquity_deg, procrustes_align
from pfavatar.synth.generator import ground_truth_fit
from pfavatar.synth.config import SynthConfig

SMALL = SynthConfig(n_photos=2, width=96, height=128, gt_size=64, texture_size=128, supersample=1,
                    occluder_probability=0.0, framing=(1.0, 0.0, 0.0, 0.0))
IDS = ["img_0001", "img_0002"]


@pytest.fixture(scope="module")
def album(make_album):
    return make_album(SMALL, "fa")


@pytest.fixture(scope="module")
def truth(album):
    return fit_accuracy(ground_truth_fit(album, IDS), album)


def _rot(axis, deg):
    return rotvec_to_matrix(torch.tensor(axis, dtype=torch.float32) * math.radians(deg)).numpy()


def test_procrustes_removes_similarity():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(18, 3))
    y = 1.3 * x @ _rot([0.3, 0.9, 0.1], 40).T + [0.5, -1.0, 2.0]
    assert np.abs(procrustes_align(x, y) - y).max() < 1e-5


def test_obliquity_is_the_turn_from_square_on():
    """Camera frame: +z away from the camera, so a body whose front is -z faces it."""
    facing = _rot([0.0, 1.0, 0.0], 180.0)  # the body's +Z front turned to -z
    for deg, expected in ((0.0, 0.0), (30.0, 30.0), (-30.0, 30.0), (90.0, 90.0), (150.0, 30.0), (180.0, 0.0)):
        assert obliquity_deg(_rot([0.0, 1.0, 0.0], deg) @ facing) == pytest.approx(expected, abs=1e-3), deg


def test_ground_truth_scores_zero(truth):
    m = truth["mean"]
    assert [r["id"] for r in truth["photos"]] == IDS
    assert m["pa_mpjpe_mm"] < 1e-2 and m["mpjpe_mm"] < 1e-2 and m["rotation_error_deg"] < 0.1
    assert abs(m["obliquity_error_deg"]) < 0.1
    assert m["shape_vertex_error_mm"] == 0.0 and m["silhouette_iou"] > 0.95
    assert m["registration_cm"] < 0.01
    assert (m["photos_fitted"], m["photos_used"], m["photos_unfitted"]) == (2, 2, 0)


def test_camera_rotation_is_a_global_orientation_error(album, truth):
    fit = ground_truth_fit(album, IDS)
    for p in fit["photos"]:
        w2c = np.array(p["camera"]["w2c"])
        w2c[:3] = _rot([0.0, 0.0, 1.0], 10.0) @ w2c[:3]  # roll the camera 10 degrees about its axis
        p["camera"]["w2c"] = w2c.tolist()
    m = fit_accuracy(fit, album)["mean"]
    assert m["rotation_error_deg"] == pytest.approx(10.0, abs=0.05)
    assert m["pa_mpjpe_mm"] < 1e-2  # the world keypoints did not move
    assert m["mpjpe_mm"] > 20.0 and m["silhouette_iou"] < truth["mean"]["silhouette_iou"]


def test_obliquity_error_is_the_fits_turn_from_square_on_minus_the_truths(album):
    """Panning each fitted camera about its vertical turns the body in its view: the error is
    the fitted obliquity minus the true one (negative: the fit stands squarer to the camera)."""
    from pfavatar.evaluate.fit_accuracy import _placed
    from pfavatar.synth.generator import load_body, photo_pose

    body = load_body(album)
    true_rot = {i: _placed(body, *photo_pose(album, body)[i])[2] for i in IDS}
    for pan in (12.0, -12.0):
        fit = ground_truth_fit(album, IDS)
        for p in fit["photos"]:
            w2c = np.array(p["camera"]["w2c"])
            w2c[:3] = _rot([0.0, 1.0, 0.0], pan) @ w2c[:3]
            p["camera"]["w2c"] = w2c.tolist()
        for row in fit_accuracy(fit, album)["photos"]:
            t = true_rot[row["id"]]
            expected = obliquity_deg(_rot([0.0, 1.0, 0.0], pan) @ t) - obliquity_deg(t)
            assert row["obliquity_error_deg"] == pytest.approx(expected, abs=0.05), (pan, row["id"])
            assert abs(expected) > 1.0  # the pan does turn the body in the view


def test_translation_moves_only_the_silhouette(album, truth):
    fit = ground_truth_fit(album, IDS)
    for p in fit["photos"]:
        p["pose"]["translation"] = (np.array(p["pose"]["translation"]) + [0.15, 0.0, 0.0]).tolist()
    m = fit_accuracy(fit, album)["mean"]
    assert m["pa_mpjpe_mm"] < 1e-2 and m["mpjpe_mm"] < 1e-2 and m["rotation_error_deg"] < 0.1
    assert m["silhouette_iou"] < truth["mean"]["silhouette_iou"] - 0.1


def test_registration_is_how_far_each_pixel_lands_from_the_surface_it_shows(album):
    """Moved 4 cm sideways, the fitted body puts each pixel's colour about 4 cm from the point it
    shows (on the front and back; less where the surface turns away); moved 12 cm, three times
    as far. A fitted body of another size, placed and posed alike, misregisters too."""
    def shifted(dx):
        fit = ground_truth_fit(album, IDS)
        for p in fit["photos"]:
            p["pose"]["translation"] = (np.array(p["pose"]["translation"]) + [dx, 0.0, 0.0]).tolist()
        return fit_accuracy(fit, album)["mean"]["registration_cm"]

    near, far = shifted(0.04), shifted(0.12)
    assert 2.0 < near < 5.0 and 2.0 < far / near < 4.0, (near, far)
    taller = ground_truth_fit(album, IDS)
    taller["body"]["shape"]["height"] = min(1.0, taller["body"]["shape"]["height"] + 0.3)
    assert fit_accuracy(taller, album)["mean"]["registration_cm"] > 1.0


def test_registration_is_read_on_the_true_body_whatever_size_the_fit_gave_it(album):
    """A fitted body 10 % larger, standing 10 % farther from the camera, shows every pixel the
    same surface point as the truth: registration 0, though its canonical vertices lie centimetres
    from the true ones."""
    from types import SimpleNamespace

    from pfavatar.evaluate.fit_accuracy import registration_cm
    from pfavatar.synth.generator import load_body, photo_pose

    body = load_body(album)
    pose, cam = photo_pose(album, body)[IDS[0]]
    c = cam.center
    larger = SimpleNamespace(name=body.name, vertices=1.1 * body.vertices, faces=body.faces,
                             pose=lambda p: SimpleNamespace(vertices=c + 1.1 * (body.pose(p).vertices - c)))
    assert registration_cm(larger, pose, cam, body, pose, cam, (128, 96)) < 0.05
    assert 100 * float((larger.vertices - body.vertices).norm(dim=-1).median()) > 5.0


def test_registration_refuses_bodies_of_two_topologies():
    """The fit's triangles are read on the true body, so another mesh is an error, not a figure."""
    from types import SimpleNamespace

    from pfavatar.evaluate.fit_accuracy import registration_cm

    true = SimpleNamespace(name="anny", vertices=torch.zeros(4, 3), faces=torch.tensor([[0, 1, 2], [0, 2, 3]]))
    other = SimpleNamespace(name="anny", vertices=torch.zeros(4, 3), faces=torch.tensor([[0, 1, 3], [1, 2, 3]]))
    with pytest.raises(ValueError, match="do not share a topology"):
        registration_cm(other, None, None, true, None, None, (8, 8))


def test_articulation_error_and_unfitted_photos(album):
    fit = ground_truth_fit(album, IDS)
    bent = fit["photos"][0]["pose"]["rotvecs"]
    bent["lowerarm01.L"] = (np.array(bent.get("lowerarm01.L", [0.0, 0.0, 0.0])) + [0.0, 0.0, math.radians(60)]).tolist()
    fit["photos"][1] = {"id": "img_0002", "width": 96, "height": 128, "fitted": False, "used": False, "reason": "too few keypoints"}
    acc = fit_accuracy(fit, album)
    assert [r["id"] for r in acc["photos"]] == ["img_0001"]
    m = acc["mean"]
    assert m["pa_mpjpe_mm"] > 5.0 and m["rotation_error_deg"] < 0.1
    assert (m["photos_fitted"], m["photos_unfitted"]) == (1, 1)


def test_shape_error(album):
    fit = ground_truth_fit(album, IDS)
    fit["body"]["shape"]["height"] = min(1.0, fit["body"]["shape"]["height"] + 0.3)
    m = fit_accuracy(fit, album)["mean"]
    assert m["shape_vertex_error_mm"] > 5.0


def test_seen_error_ignores_what_the_photo_does_not_show(album, tmp_path):
    """An arm the photo does not show bent wrong counts in pa_mpjpe_mm, not in pa_mpjpe_seen_mm."""
    import json
    import shutil

    copy = tmp_path / "fa"
    shutil.copytree(album, copy)
    kp_file = copy / "gt" / "keypoints" / "img_0001.json"
    kp = json.loads(kp_file.read_text())
    kp["body"] = [[x, y, 0.0] if i in (6, 7) else [x, y, c] for i, (x, y, c) in enumerate(kp["body"])]  # left elbow, wrist unseen
    kp_file.write_text(json.dumps(kp))
    fit = ground_truth_fit(copy, IDS)
    bent = fit["photos"][0]["pose"]["rotvecs"]
    bent["lowerarm01.L"] = (np.array(bent.get("lowerarm01.L", [0.0, 0.0, 0.0])) + [0.0, 0.0, math.radians(60)]).tolist()
    row = fit_accuracy(fit, copy)["photos"][0]
    assert row["pa_mpjpe_mm"] > 5.0 and row["pa_mpjpe_seen_mm"] < 0.5 * row["pa_mpjpe_mm"]


def test_the_refined_fit_scores_what_boothavatar_refined(album, truth):
    """photo_params.json rows put their refined camera and pose in place of the fitted ones; a
    photo without a refined row keeps its fit."""
    from pfavatar.evaluate.fit_accuracy import refined_fit

    fit = ground_truth_fit(album, IDS)
    bent = {**fit["photos"][0]["pose"], "rotvecs": {**fit["photos"][0]["pose"]["rotvecs"], "lowerarm01.L": [0.0, 0.0, math.radians(60)]}}
    w2c = np.array(fit["photos"][1]["camera"]["w2c"])
    w2c[:3] = _rot([0.0, 0.0, 1.0], 10.0) @ w2c[:3]
    refined = refined_fit(fit, [{"id": "img_0001", "pose": bent}, {"id": "img_0002", "w2c": w2c.tolist()}])
    rows = {r["id"]: r for r in fit_accuracy(refined, album)["photos"]}
    assert rows["img_0001"]["pa_mpjpe_mm"] > 5.0 and rows["img_0001"]["rotation_error_deg"] < 0.1
    assert rows["img_0002"]["rotation_error_deg"] == pytest.approx(10.0, abs=0.05) and rows["img_0002"]["pa_mpjpe_mm"] < 1e-2
    assert refined_fit(fit, []) == fit
