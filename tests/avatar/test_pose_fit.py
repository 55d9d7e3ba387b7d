import numpy as np
import torch

from pfavatar.avatar.fit import FitConfig, fit_photos
from pfavatar.body.camera import Camera

# A toy body: OpenPose-18 points in the world convention (faces +Z, left = +X); pose = 2 arm angles.
BASE = np.array([
    [0, 1.62, 0.08], [0, 1.45, 0], [-0.18, 1.45, 0], [-0.3, 1.2, 0], [-0.4, 0.98, 0], [0.18, 1.45, 0],
    [0.3, 1.2, 0], [0.4, 0.98, 0], [-0.1, 0.95, 0], [-0.12, 0.5, 0], [-0.13, 0.08, 0], [0.1, 0.95, 0],
    [0.12, 0.5, 0], [0.13, 0.08, 0], [-0.035, 1.66, 0.07], [0.035, 1.66, 0.07], [-0.075, 1.64, 0], [0.075, 1.64, 0],
])


def joints_fn(pose):
    j = torch.tensor(BASE, dtype=torch.float32).expand(pose.shape[0], 18, 3).clone()
    for side, (sh, el, wr), sign in ((0, (2, 3, 4), -1.0), (1, (5, 6, 7), 1.0)):
        a = pose[:, side]
        c, s = torch.cos(a), torch.sin(a)
        for k in (el, wr):
            d = j[:, k] - j[:, sh]
            x = c * d[:, 0] - sign * s * d[:, 1]
            y = sign * s * d[:, 0] + c * d[:, 1]
            j[:, k] = torch.stack([j[:, sh, 0] + x, j[:, sh, 1] + y, j[:, k, 2]], -1)
    return j


def test_fit_recovers_camera_and_pose():
    true_pose = torch.tensor([[0.6, -0.4]])
    cam = Camera.orbit(30, 5, 3.0, 50, 384, 512, target=(0, 0.9, 0))
    pix, _ = cam.project(joints_fn(true_pose)[0].numpy())
    kp = np.concatenate([pix, np.ones((18, 1))], 1)
    kp[10, 2] = 0  # a missing ankle
    fit = fit_photos([kp, np.zeros((18, 3))], [(384, 512), (384, 512)], joints_fn, 2,
                     FitConfig(global_iters=80, pose_iters=200))
    assert fit[1] is None  # no keypoints: not fitted
    f = fit[0]
    assert f.ok and f.error < 0.01, f.error
    assert np.allclose(f.pose, true_pose.numpy()[0], atol=0.1)
    assert torch.allclose(f.camera.center, cam.center, atol=0.25)
