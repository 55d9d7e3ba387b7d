import numpy as np
import torch

from pfavatar.body.camera import Camera
from pfavatar.body.sampler import CameraSampler, CameraSamplerConfig, PartZoom, view_label, widen
from pfavatar.body.skeleton import project_keypoints, skeleton_map
from pfavatar.pose.openpose import palette


def test_view_labels():
    assert view_label(0) == "front" and view_label(30) == "front" and view_label(-30) == "front"
    assert view_label(90) == "side" and view_label(-100) == "side"
    assert view_label(180) == "back" and view_label(-170) == "back" and view_label(200) == "back"
    assert view_label(0, 70) == "overhead"


def test_ranges_widen_with_progress():
    assert widen((0, 10), (-10, 40), 0.0, 0.5) == (0, 10)
    assert widen((0, 10), (-10, 40), 0.25, 0.5) == (-5, 25)
    assert widen((0, 10), (-10, 40), 0.9, 0.5) == (-10, 40)


def test_sampler_deterministic_and_zoom_targets(body):
    cfg = CameraSamplerConfig(width=64, height=64, face=PartZoom(0.5, (0.4, 0.5)), hands=PartZoom(0.3, (0.3, 0.4)))
    s = CameraSampler(body, cfg)
    a = [s.sample(np.random.default_rng(7), progress=0.3) for _ in range(1)]
    b = [s.sample(np.random.default_rng(7), progress=0.3) for _ in range(1)]
    assert torch.equal(a[0].camera.w2c, b[0].camera.w2c)
    g = torch.Generator().manual_seed(1)
    parts = [s.sample(g).part for _ in range(200)]
    assert 0.35 < parts.count("face") / 200 < 0.65
    face = s.sample(np.random.default_rng(0), part="face")
    kp, _ = body.keypoints()
    centre = kp[[0, 14, 15, 16, 17]].mean(0, keepdim=True)
    pix, depth = face.camera.project(centre)
    assert (pix[0] - 32).abs().max() < 4  # the face centre near the image centre
    assert 0.35 < float(depth[0]) < 0.55
    nose, _ = face.camera.project(kp[:1])
    assert ((nose >= 0) & (nose < 64)).all()
    early = [s.sample(np.random.default_rng(i), progress=0.0, part="body") for i in range(50)]
    assert all(0 <= c.elevation_deg <= 20 for c in early)


def test_side_view_hides_far_shoulder(body):
    # Camera on +X = the body's left side: the right shoulder/elbow/hip are behind the torso.
    cam = Camera.orbit(90, 0, 3.0, 40, 256, 256, target=(0, 0.9, 0))
    sk = project_keypoints(body, cam)
    conf = sk.body[:, 2]
    assert conf[5] == 1 and conf[2] == 0  # left shoulder seen, right shoulder hidden
    assert conf[15] == 1 and conf[14] == 0  # left eye seen, right eye hidden
    front = project_keypoints(body, Camera.orbit(0, 0, 3.0, 40, 256, 256, target=(0, 0.9, 0)))
    assert front.body[:, 2].all()  # nothing hidden from the front in the A-pose
    back = project_keypoints(body, Camera.orbit(180, 0, 3.0, 40, 256, 256, target=(0, 0.9, 0)))
    assert back.body[0, 2] == 0 and back.body[2, 2] == 1  # nose hidden from behind, shoulders seen


def test_skeleton_map_uses_openpose_palette(body):
    cam = Camera.orbit(0, 0, 3.0, 40, 128, 128, target=(0, 0.9, 0))
    img, sk = skeleton_map(body, cam)
    assert img.shape == (128, 128, 3) and img.dtype == np.uint8
    colours = {tuple(c) for c in img.reshape(-1, 3)}
    assert len(colours - palette()) == 0  # only the convention's colours (no antialiasing in cv2 fill)
    assert (img.sum(-1) > 0).mean() > 0.01
