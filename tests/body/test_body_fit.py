"""The album body fit recovers a known pose, camera and shape from its own keypoints and masks."""

from dataclasses import replace

import numpy as np
import pytest

from pfavatar.body.anny_model import AnnyModel
from pfavatar.body.camera import Camera, look_at
from pfavatar.body.album_fit import PhotoInput
from pfavatar.body.fit import FitConfig, fit_album
from pfavatar.body.fit_terms import silhouette
from pfavatar.body.skeleton import project_keypoints
from pfavatar.evaluate.fit_accuracy import photo_errors, shape_vertex_error_mm

FAST = FitConfig(global_iters=40, pose_iters=100, refine_iters=60, refine_rounds=1, unknown_stature="fitted")


def album(model: AnnyModel, shape: dict):
    """Three photos (keypoints and masks) of the woman with `shape` over the typical one."""
    true = model.build({**model.typical_shape("woman"), **shape})
    poses = [
        true.make_pose({"l_shoulder": [0, 0, -0.5], "r_elbow": [0, 0, 0.8], "r_hip": [-0.3, 0, 0]}),
        true.make_pose({"l_knee": [0.6, 0, 0], "l_hip": [-0.4, 0, 0], "r_shoulder": [0, 0, 0.4]}),
        true.make_pose({"spine2": [0.15, 0.2, 0], "l_elbow": [0, -0.7, 0], "pelvis": [0, 0.5, 0]}),
    ]
    cams = [Camera.orbit(az, 8, 3.0, 50, 192, 256, target=(0, 0.85, 0)) for az in (10, 70, -35)]
    photos = []
    for i, (pose, cam) in enumerate(zip(poses, cams)):
        posed = true.pose(pose)
        kp = project_keypoints(true, cam, posed).body
        photos.append(PhotoInput(f"p{i}", np.asarray(kp, np.float64), 192, 256, silhouette(true, pose, cam).astype(np.float32)))
    return true, poses, cams, photos


@pytest.fixture(scope="module")
def scene():
    model = AnnyModel()
    return model, *album(model, {"height": 0.3, "proportions": 0.65})


def test_fit_recovers_pose_camera_and_silhouette(scene):
    model, true, poses, cams, photos = scene
    photos = photos + [PhotoInput("empty", np.zeros((18, 3)), 192, 256)]
    fit = fit_album(model, {}, true.canonical_pose, photos, FAST, class_word="woman")
    assert fit.photos[-1].pose is None and not fit.photos[-1].used and "keypoints" in fit.photos[-1].reason
    for f, pose, cam in zip(fit.photos, poses, cams):
        assert f.used, f.reason
        assert f.keypoint_error < 0.02 and f.silhouette_iou > 0.9, (f.id, f.keypoint_error, f.silhouette_iou)
        e = photo_errors(fit.body, f.pose, f.camera, true, pose, cam, silhouette(true, pose, cam))
        assert e["pa_mpjpe_mm"] < 40 and e["rotation_error_deg"] < 10, (f.id, e)
    start = model.build(model.typical_shape("woman"), true.canonical_pose)
    # absolute scale is not observable (a taller body farther away looks the same): the shape
    # must not drift from the start where the photos say nothing
    assert shape_vertex_error_mm(fit.body, true) < shape_vertex_error_mm(start, true) + 3


def test_fit_json_round_trip(scene, tmp_path):
    from pfavatar.body.album_fit import AlbumFit

    model, true, _, _, photos = scene
    fit = fit_album(model, {}, true.canonical_pose, photos[:1],
                    FitConfig(global_iters=5, pose_iters=5, refine_rounds=0), class_word="woman")
    back = AlbumFit.from_json(fit.to_json(), model)
    assert back.body.shape == fit.body.shape
    f0, f1 = fit.photos[0], back.photos[0]
    assert np.allclose(f0.camera.w2c.numpy(), f1.camera.w2c.numpy(), atol=1e-5)
    assert np.allclose(f0.pose.rotvecs.numpy(), f1.pose.rotvecs.numpy(), atol=1e-5)
    assert f0.used == f1.used


def test_coverage_of_upper_body_photos_reports_invented_legs(scene):
    """The true bodies of three photos (front-left, side, front-right) see most of the body but
    little of its back; the same photos cut at the waist leave legs and feet to be invented."""
    from pfavatar.body.coverage import album_coverage, coverage_lines
    from pfavatar.body.album_fit import AlbumFit, PhotoFit

    _, true, poses, cams, photos = scene
    fit = AlbumFit(true, [PhotoFit(p.id, pose, cam, used=True) for p, pose, cam in zip(photos, poses, cams)])
    masks = {p.id: p.mask for p in photos}
    full = album_coverage(fit, masks)
    assert full["regions"]["legs"] > 0.5 and full["sides"]["front"] > 0.8 and full["sides"]["back"] < full["sides"]["front"]
    assert "legs" not in full["invented"]
    upper = {k: np.where(np.arange(m.shape[0])[:, None] < 0.4 * m.shape[0], m, 0.0) for k, m in masks.items()}
    cut = album_coverage(fit, upper)
    assert cut["regions"]["legs"] < 0.05 and {"legs", "feet"} <= set(cut["invented"])
    assert cut["regions"]["head"] == full["regions"]["head"] > 0.15  # the head is above the cut
    assert "legs" in coverage_lines(cut)[1]


def test_given_stature_is_held_while_the_shape_is_fitted(scene):
    """A typed height fixes the scale the photos cannot show: the fitted body's crown-to-sole
    height equals it within 5 mm, the other shape parameters still move, and the record says so."""
    model, true, _, _, photos = scene
    blind = fit_album(model, {}, true.canonical_pose, photos, FAST, class_word="woman")
    given = fit_album(model, {}, true.canonical_pose, photos, replace(FAST, height_m=round(true.stature, 2)), class_word="woman")
    assert abs(given.body.stature - round(true.stature, 2)) < 0.005, (given.body.stature, true.stature)
    assert abs(blind.body.stature - true.stature) > 0.02  # the start (a typical woman) is taller than this one
    start = model.build(model.typical_shape("woman"), true.canonical_pose).shape
    moved = [n for n in given.body.shape if n != "height" and abs(given.body.shape[n] - start.get(n, 0.5)) > 1e-3]
    assert moved, "only the stature parameter changed: the shape was not fitted"
    assert {k: given.stature[k] for k in ("value_m", "given_m", "source")} == {"value_m": round(given.body.stature, 4), "given_m": round(true.stature, 2), "source": "given"}
    assert blind.stature["source"] == "fitted" and blind.stature["given_m"] is None
    assert shape_vertex_error_mm(given.body, true) < shape_vertex_error_mm(blind.body, true)


def test_an_unknown_stature_is_held_at_the_typical_adults():
    """Without a typed height the photos cannot fix the scale: `unknown_stature: typical` keeps the
    typical woman's stature while it fits the rest of the shape. A very tall, thin woman's photos, fitted with
    no shape prior, pull a free stature off the typical one; the held one stays within 2 mm."""
    model = AnnyModel()
    true, _, _, photos = album(model, {"height": 0.9, "weight": 0.2, "proportions": 0.3})
    loose = replace(FAST, shape_prior=0.0, shape_lr=0.01)
    typical = model.build(model.typical_shape("woman"), true.canonical_pose)
    held = fit_album(model, {}, true.canonical_pose, photos, replace(loose, unknown_stature="typical"), class_word="woman")
    free = fit_album(model, {}, true.canonical_pose, photos, loose, class_word="woman")
    assert abs(free.body.stature - typical.stature) > 0.005, (free.body.stature, typical.stature)
    assert abs(held.body.stature - typical.stature) < 0.002, (held.body.stature, typical.stature)
    assert abs(held.body.shape["weight"] - typical.shape.get("weight", 0.5)) > 0.1  # the rest of the shape was fitted
    assert (held.stature["source"], free.stature["source"]) == ("typical", "fitted")


def test_an_unknown_stature_is_read_off_the_cameras_heights():
    """A tall woman photographed, as phones are, from 1.2-1.5 m: fitted at the typical woman's
    stature her cameras stand too low against the body, so the stature they imply is hers; the
    second fit holds it, and the record says how it was found. A height given far from what the
    cameras imply is called into doubt."""
    from pfavatar.body.stature import doubts_given, stature_from_cameras, stature_line

    model = AnnyModel()
    true = model.build({**model.typical_shape("woman"), "height": 0.7})
    poses = [true.make_pose({"l_shoulder": [0, 0, -0.5], "r_hip": [-0.3, 0, 0]}), true.make_pose({"r_shoulder": [0, 0, 0.4]}),
             true.make_pose({"l_elbow": [0, -0.7, 0], "pelvis": [0, 0.5, 0]}), true.make_pose({"l_knee": [0.5, 0, 0], "l_hip": [-0.3, 0, 0]})]
    photos = []
    for i, (pose, az, h) in enumerate(zip(poses, (10, 70, -35, 150), (1.2, 1.5, 1.3, 1.4))):
        eye = (3.6 * np.sin(np.radians(az)), h, 3.6 * np.cos(np.radians(az)))
        cam = Camera.from_fov(50, 192, 256, look_at(eye, (0, 0.5 * true.stature, 0)))
        kp = project_keypoints(true, cam, true.pose(pose)).body
        photos.append(PhotoInput(f"p{i}", np.asarray(kp, np.float64), 192, 256, silhouette(true, pose, cam).astype(np.float32)))
    cfg = replace(FAST, unknown_stature="cameras")
    typical = model.build(model.typical_shape("woman"), true.canonical_pose).stature
    fit = fit_album(model, {}, true.canonical_pose, photos, cfg, class_word="woman")
    assert true.stature - typical > 0.3, (true.stature, typical)
    assert abs(fit.body.stature - true.stature) < 0.4 * (true.stature - typical), (fit.body.stature, true.stature, typical)
    rec = fit.stature
    assert rec["source"] == "cameras" and rec["given_m"] is None and rec["cameras"]["photos"] == 4
    assert abs(rec["value_m"] - rec["cameras"]["value_m"]) < 0.005 and abs(rec["cameras"]["typical_m"] - typical) < 0.01
    assert rec["cameras"]["typical_m"] < rec["value_m"] <= rec["cameras"]["cameras_m"]  # weighed against the typical adult
    assert stature_from_cameras(1.62, [1.1, 1.2], 1.35, 0.2, 0.1) is None  # two cameras are too few to tell
    assert stature_from_cameras(1.62, [1.1, 1.2, -0.3], 1.35, 0.2, 0.1) is None  # a camera below the ground is no camera
    assert stature_from_cameras(1.62, [1.1, 1.2, 1.3, -0.3], 1.35, 0.2, 0.1) == stature_from_cameras(1.62, [1.1, 1.2, 1.3], 1.35, 0.2, 0.1)
    # a given height is checked against the cameras: a typo is called into doubt, the truth is not
    typo = fit_album(model, {}, true.canonical_pose, photos, replace(cfg, height_m=1.4), class_word="woman").stature
    right = fit_album(model, {}, true.canonical_pose, photos, replace(cfg, height_m=round(true.stature, 2)), class_word="woman").stature
    assert typo["source"] == right["source"] == "given" and doubts_given(typo) and not doubts_given(right), (typo, right)
    assert "check subjects.ann.height_m" in stature_line(typo, "ann") and "check" not in stature_line(right, "ann")
    tight = stature_from_cameras(1.62, [1.15, 1.15, 1.16, 1.14], 1.35, 0.2, 0.1)
    loose = stature_from_cameras(1.62, [0.8, 1.5, 0.9, 1.4], 1.35, 0.2, 0.1)
    assert tight["weight"] > loose["weight"] and tight["cameras_m"] > 1.62 * 1.35 / 1.16


def test_the_record_and_the_summary_say_where_the_stature_came_from(scene):
    """A body shape given whole (the gt_body track) is recorded as the shape's stature, not as
    fitted; the summary's line for a stature nobody gave says how to give it."""
    from pfavatar.body.stature import stature_line

    model, true, _, _, photos = scene
    quick = replace(FAST, fit_shape=False, refine_rounds=0)
    shaped = fit_album(model, dict(true.shape), true.canonical_pose, photos, quick, class_word="woman")
    assert shaped.stature["source"] == "shape" and abs(shaped.stature["value_m"] - true.stature) < 1e-3
    typical = fit_album(model, {}, true.canonical_pose, photos, quick, class_word="woman")
    assert typical.stature["source"] == "fitted"  # nothing given: the typical adult's shape, held
    lines = {src: stature_line({"value_m": 1.62, "given_m": 1.62 if src == "given" else None, "source": src,
                                "cameras": {"photos": 7}}, "ann")
             for src in ("given", "shape", "ground_truth", "typical", "fitted", "cameras")}
    assert lines["given"] == "body stature 1.62 m: the given height (1.62 m)"
    assert "7 photos' cameras" in lines["cameras"]
    for src in ("typical", "fitted", "cameras"):
        assert "no height given" in lines[src] and "subjects.ann.height_m" in lines[src], lines[src]
    for src in ("given", "shape", "ground_truth"):
        assert "height_m" not in lines[src], lines[src]
    assert len(set(lines.values())) == 6
    assert stature_line({}) == "body stature: not recorded"


def test_world_keypoints_decide_a_limbs_depth():
    """An arm reaching towards the camera and one reaching away project alike; the detector's 3D
    keypoints say which, and the fit follows them either way."""
    model = AnnyModel()
    true = model.build(model.typical_shape("woman"))
    cam = Camera.orbit(0, 5, 3.0, 50, 192, 256, target=(0, 0.85, 0))
    pose = true.make_pose({"r_shoulder": [-0.9, 0, 0]})
    posed = true.pose(pose)
    kp = np.asarray(project_keypoints(true, cam, posed).body, np.float64)
    world = cam.to_camera(true.keypoints(posed)[0]).numpy().astype(np.float64)
    assert world[2, 2] - world[4, 2] > 0.15  # the right wrist (4) is nearer the camera than its shoulder (2)
    away = world.copy()
    away[[3, 4], 2] = 2 * world[2, 2] - world[[3, 4], 2]  # elbow and wrist mirrored in depth about the shoulder
    photo = PhotoInput("p", kp, 192, 256, silhouette(true, pose, cam).astype(np.float32))
    for said, sign in ((world, 1), (away, -1)):
        fit = fit_album(model, dict(true.shape), true.canonical_pose, [replace(photo, world=said)], replace(FAST, world_weight=0.01))
        f = fit.photos[0]
        c = f.camera.to_camera(fit.body.keypoints(fit.body.pose(f.pose))[0]).numpy()
        assert f.used and sign * (c[2, 2] - c[4, 2]) > 0.1, (sign, c[2, 2] - c[4, 2], f.reason)


def test_a_face_close_up_is_sized_by_its_face_box():
    """In face close-ups the detector guesses the neck and shoulders of a body cut off below them
    (here 10 cm high) and draws the ears in towards the nose: the keypoints shrink the head. The
    face box the pose stage records holds the head's width, and the close-ups stay in use."""
    model = AnnyModel()
    true = model.build(model.typical_shape("woman"))
    nose_y = float(true.keypoints()[0][0, 1])
    photos, truth = [], []
    for i, az in enumerate((10, -20, 25)):
        cam = Camera.orbit(az, 5, 0.75, 45, 192, 256, target=(0, nose_y - 0.04, 0))
        pose = true.make_pose({"head": [0.1 * i, 0.2 * i - 0.2, 0]})
        posed = true.pose(pose)
        kp = np.asarray(project_keypoints(true, cam, posed).body, np.float64)
        assert not kp[[3, 4, 6, 7, 8, 9, 10, 11, 12, 13], 2].any()  # nothing below the shoulders in frame
        kp[[1, 2, 5], 1] -= float(cam.K[1, 1]) * 0.10 / 0.75
        ears = [j for j in (16, 17) if kp[j, 2] > 0]
        kp[ears, :2] = kp[0, :2] + 0.6 * (kp[ears, :2] - kp[0, :2])
        face, _ = cam.project(posed.vertices[true.region_mask("face")].numpy())
        box = (*face.min(0).tolist(), *face.max(0).tolist())
        photos.append(PhotoInput(f"c{i}", kp, 192, 256, silhouette(true, pose, cam).astype(np.float32), face_seen=True, face_box=box))
        truth.append(float(face[:, 0].max() - face[:, 0].min()))

    def widths(cfg):
        fit = fit_album(model, dict(true.shape), true.canonical_pose, photos, cfg)
        out = []
        for f in fit.photos:
            face, _ = f.camera.project(fit.body.pose(f.pose).vertices[fit.body.region_mask("face")].numpy())
            out.append(float(face[:, 0].max() - face[:, 0].min()))
        return np.array(out) / truth, fit

    shrunk, _ = widths(replace(FAST, face_box_weight=0.0))
    assert (shrunk < 0.8).sum() >= 2, shrunk
    held, fit = widths(replace(FAST, min_silhouette_iou=0.6))  # these bare-shouldered close-ups cover 0.61-0.64 of their masks
    assert ((held > 0.9) & (held < 1.12)).all(), held
    assert all(f.used and f.facing.get("close_up") for f in fit.photos), [(f.reason, f.facing) for f in fit.photos]


def test_a_face_close_ups_guessed_shoulders_leave_its_fit():
    """The detector draws a cut-off body's neck and shoulders where it guesses them (on synth5 at
    0.68-0.85 of their width). With `close_up_shoulders` off they only place a close-up's start:
    no term of its fit counts them, while a photo that shows the body below them keeps them."""
    model = AnnyModel()
    true = model.build(model.typical_shape("woman"))
    nose_y = float(true.keypoints()[0][0, 1])
    photos = []
    for i, (az, dist, target) in enumerate(((5, 0.75, nose_y - 0.04), (-15, 0.75, nose_y - 0.04), (20, 3.0, 0.85))):
        cam = Camera.orbit(az, 5, dist, 45, 192, 256, target=(0, target, 0))
        pose = true.make_pose({"head": [0.05 * i, 0.1 * i - 0.1, 0]})
        posed = true.pose(pose)
        kp = np.asarray(project_keypoints(true, cam, posed).body, np.float64)
        kp[[2, 5], :2] = kp[1, :2] + 0.6 * (kp[[2, 5], :2] - kp[1, :2])
        face, _ = cam.project(posed.vertices[true.region_mask("face")].numpy())
        box = (*face.min(0).tolist(), *face.max(0).tolist())
        photos.append(PhotoInput(f"c{i}", kp, 192, 256, silhouette(true, pose, cam).astype(np.float32), face_seen=True, face_box=box))
    seen = [int((p.keypoints[:, 2] >= FAST.min_confidence).sum()) for p in photos]
    assert all(photos[n].keypoints[[1, 2, 5], 2].all() for n in range(3))
    cfg = replace(FAST, global_iters=10, pose_iters=20, refine_iters=10)
    kept = fit_album(model, dict(true.shape), true.canonical_pose, photos, replace(cfg, close_up_shoulders=True)).photos
    left = fit_album(model, dict(true.shape), true.canonical_pose, photos, replace(cfg, close_up_shoulders=False)).photos
    assert [f.facing.get("close_up", False) for f in left] == [True, True, False]
    assert [f.keypoints_used for f in kept] == seen
    assert [f.keypoints_used for f in left] == [seen[0] - 3, seen[1] - 3, seen[2]]


def test_the_camera_priors_price_a_rolled_camera_and_a_height_off_the_typical_but_not_a_close_ups():
    """A level camera at the prior's height costs nothing; a rolled one pays for its roll about
    its own axis, whatever way it faces; a camera held off the typical height pays, unless the
    photo is a face close-up (taken at the face, whatever the stature) or shows an ankle (the
    keypoints down to the feet show the pitch)."""
    import torch

    from pfavatar.body.fit import _Batch, _camera_terms

    cfg = FitConfig(roll_weight=1.0, camera_height_weight=1.0, camera_height_m=1.35, camera_height_sd=0.2)

    def cost(roll_deg: float, height: float, az: float = 30.0, close_up: bool = False, ankle: bool = False) -> float:
        cam = Camera.orbit(az, 0.0, 3.0, 50, 192, 256, target=(0, height, 0))
        w2c = cam.w2c.double()
        c, s = np.cos(np.radians(roll_deg)), np.sin(np.radians(roll_deg))
        w2c[:3] = torch.tensor([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=torch.float64) @ w2c[:3]
        z = torch.zeros(1, 3, dtype=torch.float64)
        conf = torch.zeros(1, 18, dtype=torch.float64)
        conf[0, 10] = float(ankle)
        b = _Batch(*(torch.zeros(1, 18, 3, dtype=torch.float64),) * 2, conf,
                   torch.tensor([[192.0, 256.0]], dtype=torch.float64), torch.ones(1, dtype=torch.float64),
                   torch.ones(1, dtype=torch.float64), w2c[None, :3, :3], w2c[None, :3, 3], torch.zeros(1, 1), z,
                   face_w=torch.tensor([40.0 if close_up else 0.0], dtype=torch.float64))
        return float(_camera_terms(b, b.rotation(), cfg)[0])

    assert cost(0.0, 1.35) < 1e-9 and cost(0.0, 1.35, az=-120.0) < 1e-9
    assert cost(10.0, 1.35) == pytest.approx(np.sin(np.radians(10.0)) ** 2, rel=1e-3)
    assert cost(-10.0, 1.35, az=-120.0) == pytest.approx(cost(10.0, 1.35), rel=1e-3)
    assert cost(0.0, 1.75) == pytest.approx(4.0, rel=1e-3)
    assert cost(0.0, 1.75, close_up=True) < 1e-9 and cost(0.0, 1.75, ankle=True) < 1e-9
