"""The girth step: the masks' area sets the body's width where a chamfer lets pose errors decide."""

import json

import numpy as np
import pytest

from pfavatar.body.anny_model import AnnyModel
from pfavatar.body.camera import Camera
from pfavatar.body.fit_terms import silhouette
from pfavatar.body.girth import GirthView, area_ratio, fit_girth


@pytest.fixture(scope="module")
def views():
    """Three views of a heavy woman (Anny weight 0.85, stature 1.62 m), a little off in pose."""
    model = AnnyModel()
    true = model.build({**model.typical_shape("woman"), "weight": 0.85})
    cams = [Camera.orbit(az, 8, 3.0, 50, 192, 256, target=(0, 0.85, 0)) for az in (10, 80, 200)]
    poses = [true.make_pose({"l_shoulder": [0, 0, -0.4], "r_hip": [-0.3, 0, 0]}),
             true.make_pose({"l_knee": [0.5, 0, 0]}), true.make_pose({"pelvis": [0, 0.3, 0]})]
    masks = [silhouette(true, p, c) for p, c in zip(poses, cams)]
    # the fitted poses miss the truth by a few degrees at every joint the truth moved
    fitted = [true.make_pose({"l_shoulder": [0, 0, -0.3], "r_hip": [-0.2, 0, 0.05]}),
              true.make_pose({"l_knee": [0.4, 0, 0]}), true.make_pose({"pelvis": [0, 0.22, 0]})]
    return model, true, [GirthView(p, c, m) for p, c, m in zip(fitted, cams, masks)]


def test_a_body_too_narrow_is_widened_to_the_masks_area_at_its_stature(views):
    model, true, vs = views
    start = model.build({**true.shape, "weight": 0.5}, true.canonical_pose)
    assert area_ratio(start, vs) > 1.02  # the narrow body covers too little of every mask
    body, record = fit_girth(model, start, vs, held_m=true.stature)
    assert abs(body.shape["weight"] - 0.85) < 0.1, record
    assert abs(body.stature - true.stature) < 0.002
    assert abs(record["area_ratio"] - 1.0) < 0.01 and record["start"] == 0.5 and record["photos"] == 3
    assert json.loads(json.dumps(record)) == record


def test_a_body_too_wide_is_narrowed(views):
    model, true, vs = views
    wide = model.build({**true.shape, "weight": 1.0}, true.canonical_pose)
    body, _ = fit_girth(model, wide, vs)
    assert body.shape["weight"] < 0.95
    assert abs(area_ratio(body, vs) - 1.0) < abs(area_ratio(wide, vs) - 1.0)


def test_the_fit_records_the_girth_step_in_fit_json():
    from pfavatar.body.album_fit import AlbumFit, PhotoInput
    from pfavatar.body.fit import FitConfig, fit_album
    from pfavatar.body.skeleton import project_keypoints

    model = AnnyModel()
    true = model.build({**model.typical_shape("woman"), "weight": 0.8})
    photos = []
    for i, az in enumerate((0, 60, -40)):
        cam = Camera.orbit(az, 8, 3.0, 50, 192, 256, target=(0, 0.85, 0))
        pose = true.make_pose({})
        kp = project_keypoints(true, cam, true.pose(pose)).body
        photos.append(PhotoInput(f"p{i}", np.asarray(kp, np.float64), 192, 256, silhouette(true, pose, cam).astype(np.float32)))
    cfg = FitConfig(global_iters=20, pose_iters=40, refine_iters=30, refine_rounds=1, fit_girth=True, height_m=true.stature)
    fit = fit_album(model, {}, true.canonical_pose, photos, cfg, class_word="woman")
    assert fit.girth["parameter"] == "weight" and fit.girth["photos"] == 3
    assert fit.body.shape["weight"] > 0.65, fit.girth
    back = AlbumFit.from_json(json.loads(json.dumps(fit.to_json())), model)
    assert back.girth == fit.girth
    assert "girth" not in fit_album(model, {}, true.canonical_pose, photos,
                                    FitConfig(global_iters=5, pose_iters=5, refine_iters=5, refine_rounds=1, fit_girth=False),
                                    class_word="woman").to_json()
