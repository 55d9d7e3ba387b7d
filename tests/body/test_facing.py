"""A photo whose keypoints say "front" while the body shows its back (left and right swapped, as
detectors report back views) is fitted facing the right way once the album's colours vote."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from pfavatar.body.anny_model import AnnyModel
from pfavatar.body.camera import Camera
from pfavatar.body.facing import SurfaceColours, consensus_choice, mirrored
from pfavatar.body.album_fit import PhotoInput
from pfavatar.body.fit import FitConfig, fit_album
from pfavatar.body.fit_terms import silhouette
from pfavatar.body.raster import render_mesh
from pfavatar.body.skeleton import project_keypoints
from pfavatar.evaluate.fit_accuracy import photo_errors

FAST = FitConfig(global_iters=30, pose_iters=60, refine_rounds=0, mask_resolution=128)
AZIMUTHS = (0, 30, -35, 180)  # the last photo shows the back, in the canonical pose: its mirror image fits as well
BACK = len(AZIMUTHS) - 1
W, H = 96, 128


def front_back_colours(body) -> torch.Tensor:
    """Red on the front half of every horizontal slice of the canonical body, blue on the back."""
    v = body.vertices
    slab = (v[:, 1] / 0.05).long()
    centre = torch.zeros(int(slab.max()) + 1).index_reduce_(0, slab, v[:, 2], "mean", include_self=False)
    front = v[:, 2] > centre[slab]
    return torch.where(front[:, None], torch.tensor([0.9, 0.25, 0.2]), torch.tensor([0.2, 0.3, 0.9]))


@pytest.fixture(scope="module")
def album():
    model = AnnyModel()
    true = model.build(model.typical_shape("woman"))
    colours = front_back_colours(true)
    photos, truth = [], []
    for i, az in enumerate(AZIMUTHS):
        pose = true.zero_pose() if i == BACK else true.make_pose({"l_shoulder": [0, 0, -0.3 - 0.1 * i], "r_elbow": [0, 0, 0.5]})
        cam = Camera.orbit(az, 5, 3.0, 50, W, H, target=(0, 0.85, 0))
        posed = true.pose(pose)
        kp = np.asarray(project_keypoints(true, cam, posed).body, np.float64)
        if i == BACK:
            kp = mirrored(kp)
        image = render_mesh(cam, posed.vertices, true.faces, vertex_colors=colours, light=None).rgb
        photos.append(PhotoInput(f"p{i}", kp, W, H, silhouette(true, pose, cam).astype(np.float32), image))
        truth.append((pose, cam))
    return model, true, photos, truth


def rotation_errors(fit, true, truth):
    return [photo_errors(fit.body, f.pose, f.camera, true, pose, cam, silhouette(true, pose, cam))["rotation_error_deg"]
            for f, (pose, cam) in zip(fit.photos, truth)]


def test_flipped_back_view_is_found_by_colour(album):
    model, true, photos, truth = album
    blind = fit_album(model, dict(true.shape), true.canonical_pose, [replace(p, image=None) for p in photos], FAST)
    assert rotation_errors(blind, true, truth)[BACK] > 90  # the keypoints alone fit the front
    fit = fit_album(model, dict(true.shape), true.canonical_pose, photos, FAST)
    errors = rotation_errors(fit, true, truth)
    assert errors[BACK] < 30 and fit.photos[BACK].facing["mirrored"], (errors, fit.photos[BACK].facing)
    assert max(errors) < 30, errors
    assert all(f.used for f in fit.photos), [f.reason for f in fit.photos]
    front = [f.facing["colour_disagreement"] for f in fit.photos[:BACK]]  # the back photo overlaps too few others to be scored
    assert all(0 < d < FAST.max_colour_disagreement for d in front), [f.facing for f in fit.photos]


def test_consensus_outvotes_one_wrong_photo():
    """Five photos see the same red vertices; one candidate of the odd photo paints them blue."""
    red, blue = np.tile([[1.0, 0.2, 0.2]], (300, 1)), np.tile([[0.2, 0.2, 1.0]], (300, 1))
    seen = np.ones(300, bool)
    agree = [[SurfaceColours(red, seen)] for _ in range(4)]
    odd = [SurfaceColours(blue, seen), SurfaceColours(red, seen)]
    picks, scores = consensus_choice(agree + [odd])
    assert picks == [0, 0, 0, 0, 1] and max(scores) < 1e-6
    picks, scores = consensus_choice(agree + [[SurfaceColours(blue, seen)]])
    assert scores[-1] > 0.5 and max(scores[:-1]) < 1e-6
    unseen = SurfaceColours(red, np.zeros(300, bool))  # paints where no other photo looked: no evidence either way
    picks, _ = consensus_choice(agree + [[SurfaceColours(blue, seen), unseen]])
    assert picks[-1] == 1  # it replaces a pick that disagrees
    slightly = SurfaceColours(red * 0.9, seen)
    noisy = [[SurfaceColours(red * (1 + 0.1 * k), seen)] for k in range(4)]
    picks, _ = consensus_choice(noisy + [[slightly, unseen]])
    assert picks[-1] == 0  # but not one that agrees as well as the others do


def test_a_seen_face_rules_out_the_back_view_its_keypoints_also_fit(album):
    """A front photo whose detector swapped left and right: a back view with those labels fits its
    keypoints as well as the front does, and a plain outfit cannot tell them apart either. The
    detected face can."""
    model, true, photos, truth = album
    front = replace(photos[0], keypoints=mirrored(photos[0].keypoints), image=None)
    others = [replace(p, image=None) for p in photos[1:]]
    blind = fit_album(model, dict(true.shape), true.canonical_pose, [front] + others, FAST)
    assert rotation_errors(blind, true, truth)[0] > 90  # the labels as detected: the body turned away
    fit = fit_album(model, dict(true.shape), true.canonical_pose, [replace(front, face_seen=True)] + others, FAST)
    assert rotation_errors(fit, true, truth)[0] < 30, fit.photos[0].facing
    assert fit.photos[0].facing["face_seen"] and fit.photos[0].facing["mirrored"] and fit.photos[0].facing["ruled_out"] > 0
    assert "ruled_out" not in fit.photos[1].facing  # no face, no rule


def test_facing_angle_of_a_camera_in_front_and_behind():
    from pfavatar.body.camera import look_at, orbit_eye
    from pfavatar.body.fit_facing import facing_angles
    from pfavatar.body.world import FRONT

    w2c = np.stack([look_at(orbit_eye(az, 0.0, 3.0, np.zeros(3)), np.zeros(3)) for az in (0.0, 90.0, 180.0)])
    front = torch.tensor(FRONT, dtype=torch.float64).expand(3, 3)
    angles = facing_angles(front, torch.zeros(3), torch.tensor(w2c[:, :3, :3]), torch.tensor(w2c[:, :3, 3]))
    assert np.allclose(angles.numpy(), [0, 90, 180], atol=1e-4), angles


def test_the_face_rule_judges_the_head_not_the_pelvis(album):
    """A seen face is the head's: a body facing its camera with the head turned 100 degrees on the
    neck shows no face, while a body turned 100 degrees with the head turned back can."""
    from pfavatar.body.camera import look_at, orbit_eye
    from pfavatar.body.fit_facing import head_facing_angles
    from pfavatar.body.fit_rig import FIT_JOINTS, FitRig

    model, true, _, _ = album
    rig = FitRig(None, true, [], 0.05, np.arange(10))
    centre = true.joints[true.joint_index("head")].double().numpy()
    w2c = torch.tensor(np.stack([look_at(orbit_eye(az, 0.0, 3.0, centre), centre) for az in (0.0, 100.0)]))
    pose = torch.zeros(2, FitRig.num_params, dtype=torch.float64)
    head = FIT_JOINTS.index("head")
    pose[0, 3 * head + 1] = np.radians(100.0)  # the head turned on the neck, the body facing camera 0
    pose[1, 3 * head + 1] = np.radians(100.0)  # ... towards camera 1, whose body is turned 100 degrees from it
    angles = head_facing_angles(rig, pose, w2c[:, :3, :3], w2c[:, :3, 3]).numpy()
    assert abs(angles[0] - 100.0) < 3.0 and angles[1] < 5.0, angles


def test_colours_are_asked_only_about_a_turned_body(monkeypatch):
    """Of the hypotheses whose keypoints fit about as well, the colours choose only between the
    keypoints' best and those turned at least `min_turn_deg` from it (a depth flip): a checked
    outfit paints as well a quarter turn off, so a nearer one is never theirs to pick."""
    from types import SimpleNamespace

    from pfavatar.body import fit_facing
    from pfavatar.body.kinematics import rotvec_to_matrix

    asked = []

    def first_alternative(candidates, unknown=None):
        asked.append([len(c) for c in candidates])
        return [min(1, len(c) - 1) for c in candidates], [0.0] * len(candidates)

    monkeypatch.setattr(fit_facing, "photo_colours", lambda *a, **k: None)
    monkeypatch.setattr(fit_facing, "consensus_choice", first_alternative)
    turns = (0.0, 45.0, 180.0)  # hypotheses 0, 1, 2: the keypoints' best, a near turn, a flip
    R = torch.stack([rotvec_to_matrix(torch.tensor([0.0, np.radians(a), 0.0], dtype=torch.float64)) for a in turns])
    R = R[None].repeat(3, 1, 1, 1)
    losses = torch.tensor([[1.0, 1.1, 1.2]] * 3, dtype=torch.float64)
    photos = [SimpleNamespace(id=f"p{i}", width=8, height=8, image=np.zeros((8, 8, 3)), mask=np.ones((8, 8))) for i in range(3)]
    rig = SimpleNamespace(body=None, to_pose=lambda p: None)
    args = (rig, photos, losses, R, torch.zeros(3, 3, 3), torch.zeros(3, 3, 1), torch.ones(3), 3, 0.5, 2.0, 64)
    assert fit_facing.choose_facing(*args, min_turn_deg=90.0).tolist() == [2, 2, 2]
    assert fit_facing.choose_facing(*args, min_turn_deg=0.0).tolist() == [1, 1, 1]
    assert asked == [[2, 2, 2], [3, 3, 3]]


def test_the_fitted_head_turns_to_the_detected_face_direction(album):
    """The keypoints of a frontal head, and a face mesh that saw it turned 60 degrees (BlazePose
    draws a frontal face on a profile): the fitted head follows the face's direction."""
    from pfavatar.body.fit import FACE_FRONT
    from pfavatar.body.fit_terms import ray_frame_to_camera

    model, true, photos, truth = album
    kp = photos[0].keypoints
    head = kp[[0, 14, 15, 16, 17], :2]
    box = (*(head.min(0) - 3), *(head.max(0) + 3))
    turned = np.array([np.sin(np.radians(60.0)), 0.0, -np.cos(np.radians(60.0))])
    face = replace(photos[0], image=None, face_seen=True, face_box=box, face_direction=turned)
    others = [replace(p, image=None) for p in photos[1:]]

    def head_error(cfg: FitConfig) -> float:
        fit = fit_album(model, dict(true.shape), true.canonical_pose, [face] + others, cfg).photos[0]
        reported = fit.facing["face_direction_off_deg"]
        cam = fit.camera
        G = true.transforms(fit.pose)[true.joint_index("head")].double().numpy()
        front = cam.w2c.double().numpy()[:3, :3] @ G[:3, :3] @ FACE_FRONT
        target = ray_frame_to_camera(turned, ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2), float(cam.K[0, 0]), (W, H))
        error = float(np.degrees(np.arccos(np.clip(front @ target, -1, 1))))
        assert abs(reported - error) < 1.0, (reported, error)  # fit.json says how far the head turned from the face
        return error

    assert head_error(replace(FAST, face_direction_weight=0.0)) > 35
    assert head_error(FAST) < 15


def test_a_head_left_far_from_its_detected_face_is_refitted(album):
    """A face close-up whose keypoints and mask show a frontal head, and a face mesh that saw it
    turned 75 degrees (BlazePose draws a frontal face on a profile): past the face chord's scale
    the fit gives up on the face, so the photo is fitted again with the scale widened, the new fit
    is kept as its head ends nearer the face, fit.json says from how far, and the other photos
    stay as they were."""
    from pfavatar.body.fit import BELOW_SHOULDERS

    model, true, photos, truth = album
    cam = Camera.orbit(0, 0, 0.9, 50, W, H, target=(0, 1.45, 0))
    posed = true.pose(true.zero_pose())
    kp = np.asarray(project_keypoints(true, cam, posed).body, np.float64)
    kp[list(BELOW_SHOULDERS), 2] = 0.0
    head = kp[[0, 14, 15, 16, 17], :2]
    box = (*(head.min(0) - 3), *(head.max(0) + 3))
    turned = np.array([np.sin(np.radians(75.0)), 0.0, -np.cos(np.radians(75.0))])
    close_up = PhotoInput("close", kp, W, H, silhouette(true, true.zero_pose(), cam).astype(np.float32),
                          face_seen=True, face_box=box, face_direction=turned)
    others = [replace(p, image=None) for p in photos]
    album_photos = [close_up] + others
    kept = fit_album(model, dict(true.shape), true.canonical_pose, album_photos, replace(FAST, face_refit_deg=180.0)).photos
    refit = fit_album(model, dict(true.shape), true.canonical_pose, album_photos, FAST).photos
    off = kept[0].facing["face_direction_off_deg"]
    assert off > FAST.face_refit_deg and "face_refit_from_deg" not in kept[0].facing
    assert refit[0].facing["face_refit_from_deg"] == pytest.approx(off, abs=0.2)
    assert refit[0].facing["face_direction_off_deg"] < off - 20
    for a, b in zip(kept[1:], refit[1:]):
        assert torch.equal(a.camera.w2c, b.camera.w2c) and a.pose.to_json(true.joint_names) == b.pose.to_json(true.joint_names)
