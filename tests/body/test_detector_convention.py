"""The detector's wider shoulders on a turned chest: the widening's shape, its measurement on a
synthetic album whose detections follow a known factor, and the fit that allows for it."""

import json
import numpy as np
import pytest
import torch

from pfavatar.body.album_fit import PhotoInput
from pfavatar.body.anny_model import AnnyModel
from pfavatar.body.camera import Camera
from pfavatar.body.detector_convention import L_SHOULDER, R_SHOULDER, calibrate, turn_factor, widened_shoulders
from pfavatar.body.fit import FitConfig, fit_album
from pfavatar.body.fit_terms import silhouette
from pfavatar.body.model import CanonicalPose
from pfavatar.body.skeleton import project_keypoints
from pfavatar.body.world import FRONT
from pfavatar.evaluate.fit_accuracy import photo_errors
from pfavatar.synth.config import SynthConfig
from pfavatar.synth.generator import photo_pose

KNOWN = 0.08


def front_at(deg: float) -> torch.Tensor:
    """A front turned `deg` from facing the camera (camera axes: the camera looks along +z)."""
    a = np.radians(deg)
    return torch.tensor([[np.sin(a), 0.0, -np.cos(a)]], dtype=torch.float64)


def test_the_widening_peaks_at_45_degrees_and_vanishes_square_on_and_in_profile():
    for deg, want in ((0, 0.0), (180, 0.0), (90, 0.0), (-90, 0.0), (45, 1.0), (-45, 1.0), (135, 1.0), (30, np.sqrt(3) / 2)):
        assert float(turn_factor(front_at(deg))) == pytest.approx(want, abs=0.011), deg
    pix = torch.zeros(1, 18, 2, dtype=torch.float64)
    pix[0, R_SHOULDER], pix[0, L_SHOULDER] = torch.tensor([40.0, 20.0]), torch.tensor([60.0, 20.0])
    pix[0, 8], pix[0, 11] = torch.tensor([45.0, 70.0]), torch.tensor([55.0, 70.0])  # torso 50 px long
    wide = widened_shoulders(pix, front_at(45), 0.1)
    assert float(wide[0, L_SHOULDER, 0] - wide[0, R_SHOULDER, 0]) == pytest.approx(20.0 + 0.1 * 50, abs=0.01)
    assert torch.allclose(wide[0, [R_SHOULDER, L_SHOULDER]].mean(0), pix[0, [R_SHOULDER, L_SHOULDER]].mean(0))
    assert torch.allclose(widened_shoulders(pix, front_at(0), 0.1), pix, atol=0.03)


def detections(body, pose, cam, widening: float) -> np.ndarray:
    """The body's keypoints through `cam` (culled as a photo hides them), the shoulders widened
    as the detector widens them."""
    posed = body.pose(pose)
    kp = np.asarray(project_keypoints(body, cam, posed).body, np.float64)
    pix, _ = cam.project(body.keypoints(posed)[0].numpy().astype(np.float64))
    chest = cam.w2c[:3, :3] @ posed.transforms[body.joint_index("spine3")][:3, :3] @ torch.tensor(FRONT, dtype=torch.float32)
    wide = widened_shoulders(torch.tensor(pix)[None], chest.double()[None], widening)[0].numpy()
    kp[[R_SHOULDER, L_SHOULDER], :2] = wide[[R_SHOULDER, L_SHOULDER]]
    kp[[R_SHOULDER, L_SHOULDER], 2] = 1.0
    return kp


def test_calibration_measures_a_known_widening(make_album, tmp_path):
    album = make_album(SynthConfig(n_photos=6, width=96, height=128, gt_size=32, texture_size=32, supersample=1,
                                   framing=(1.0, 0.0, 0.0, 0.0), views=(0.4, 0.6, 0.0), occluder_probability=0.0), "widening")
    spec = json.loads((album / "gt" / "subject.json").read_text())["body"]
    body = AnnyModel().build(spec["shape"], CanonicalPose(**spec["canonical"]))
    (tmp_path / "keypoints").mkdir()
    for pid, (pose, cam) in photo_pose(album, body).items():
        (tmp_path / "keypoints" / f"{pid}.json").write_text(json.dumps({"body": detections(body, pose, cam, KNOWN).tolist()}))
    report = calibrate([(album, tmp_path)])
    assert report["turned_photos"] >= 2
    assert report["shoulder_widening"] == pytest.approx(KNOWN, abs=2e-3)


def test_the_fit_allows_for_the_widening_and_keeps_a_turned_body_turned():
    """Detections that draw a 40-degree turned chest's shoulders wide: the fit that widens the
    model's shoulders alike recovers the turn (measured without: 7 degrees squarer)."""
    model = AnnyModel()
    true = model.build(model.typical_shape("woman"))
    pose = true.make_pose({"l_shoulder": [0, 0, -0.3], "r_elbow": [0, 0, 0.4]})
    cam = Camera.orbit(40, 5, 3.0, 50, 96, 128, target=(0, 0.85, 0))
    sil = silhouette(true, pose, cam)
    photo = PhotoInput("p0", detections(true, pose, cam, 0.15), 96, 128, sil.astype(np.float32))
    cfg = FitConfig(global_iters=40, pose_iters=300, refine_rounds=0, mask_resolution=128, fit_shape=False,
                    mirror_hypotheses=False, yaw_starts=1, shoulder_widening=0.15)
    fit = fit_album(model, dict(true.shape), true.canonical_pose, [photo], cfg).photos[0]
    assert abs(photo_errors(true, fit.pose, fit.camera, true, pose, cam, sil)["obliquity_error_deg"]) < 2.0
