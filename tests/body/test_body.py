import numpy as np
import pytest
import torch

from pfavatar.body.camera import Camera
from pfavatar.body.model import PARTS
from pfavatar.body.poses import PoseSampling, random_pose, walk_pose
from pfavatar.body.raster import render_mesh


def test_canonical_frame_and_a_pose(body):
    v = body.vertices
    assert abs(float(v[:, 1].min())) < 1e-5  # feet on y = 0
    assert 1.4 < float(v[:, 1].max()) < 2.1  # standing, Y up
    kp, hands = body.keypoints()
    assert kp[0, 2] > kp[16:18, 2].mean()  # nose in front of the ears: faces +Z
    assert kp[5, 0] > 0 > kp[2, 0]  # left shoulder on +X
    for s, e in ((5, 6), (2, 3)):  # upper arms ~45 degrees below horizontal
        d = (kp[e] - kp[s]).numpy()
        angle = np.degrees(np.arctan2(-d[1], abs(d[0])))
        assert 35 < angle < 55, angle
    assert hands is not None and hands.shape == (2, 21, 3)
    assert hands[0, :, 0].min() > 0.3  # left hand on the left


def test_lbs_round_trip(body):
    rng = np.random.default_rng(0)
    pose = random_pose(body, rng)
    pts = body.vertices[::5] + 0.005 * torch.randn(len(body.vertices[::5]), 3, generator=torch.Generator().manual_seed(0))
    skin = body.skinning_at(pts)
    posed = body.lbs(pts, pose, skin)
    assert (posed - pts).norm(dim=-1).max() > 0.05  # the pose actually moves points
    back = body.inverse_lbs(posed, pose, skin)
    assert (back - pts).abs().max() < 1e-4
    # Without given weights the posed mesh's nearest vertex is used: most points come back.
    back2 = body.inverse_lbs(posed, pose)
    assert float((back2 - pts).norm(dim=-1).median()) < 1e-4


def test_pose_json_round_trip(body):
    pose = walk_pose(body, 0.3)
    from pfavatar.body.model import Pose

    again = Pose.from_json(pose.to_json(body.joint_names), body.joint_names)
    assert torch.allclose(body.pose(again).vertices, body.pose(pose).vertices, atol=1e-4)


def test_parts_and_submeshes(body):
    for i, part in enumerate(PARTS):
        assert (body.part_labels == i).sum() > 100, part
    verts, faces = body.part_mesh("left_hand")
    assert faces.max() < len(verts) and len(faces) > 500
    assert verts[:, 0].min() > 0.3  # the left hand is on +X
    fv, _ = body.part_mesh("face")
    kp, _ = body.keypoints()
    assert float(fv[:, 1].min()) > float(kp[1, 1])  # the face is above the neck


def test_projected_keypoints_land_on_rendered_body(body):
    cam = Camera.orbit(20, 10, 3.0, 40, 256, 256, target=(0, 0.9, 0))
    posed = body.pose(random_pose(body, np.random.default_rng(3), PoseSampling(scale=0.5)))
    r = render_mesh(cam, posed.vertices, body.faces)
    kp, _ = body.keypoints(posed)
    pix, _ = cam.project(kp)
    mask = r.alpha > 0.5
    grown = np.zeros_like(mask)
    # Joints are inside the limbs: each one's pixel (or one within 2 px) is on the silhouette.
    for dy in range(-2, 3):
        for dx in range(-2, 3):
            grown |= np.roll(np.roll(mask, dy, 0), dx, 1)
    xs, ys = pix[:, 0].long().clamp(0, 255), pix[:, 1].long().clamp(0, 255)
    assert grown[ys.numpy(), xs.numpy()].all()


def test_unknown_shape_parameter_is_an_error():
    from pfavatar.body.anny_model import AnnyModel

    with pytest.raises(ValueError, match="unknown Anny phenotype"):
        AnnyModel().rest({"wingspan": 1.0})


def test_cache_build_lock_serialises_builders(tmp_path, monkeypatch):
    """Two builders of one cache take turns (parallel rules of a fresh results folder)."""
    import threading
    import time

    from pfavatar.body.cache import build_lock

    monkeypatch.setenv("PFAVATAR_CACHE", str(tmp_path))
    spans = []

    def build():
        with build_lock("anny"):
            start = time.monotonic()
            time.sleep(0.2)
            spans.append((start, time.monotonic()))

    threads = [threading.Thread(target=build) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    (a0, a1), (b0, b1) = sorted(spans)
    assert b0 >= a1
