import numpy as np
import torch

from pfavatar.avatar.photo_rays import build_photo_rays, composite_rays
from pfavatar.body.camera import Camera


def _sphere(n=2000, r=0.3):
    rng = np.random.default_rng(0)
    v = rng.normal(size=(n, 3))
    return r * v / np.linalg.norm(v, axis=1, keepdims=True)


def test_rays_map_back_through_inverse_skinning():
    """A body translated by +1 m in x: samples return to canonical space and a canonical ball renders its disc."""
    canon = _sphere()
    shift = np.eye(4); shift[0, 3] = 1.0
    posed = canon + shift[:3, 3]
    inv = np.broadcast_to(np.linalg.inv(shift), (len(canon), 4, 4)).copy()
    cam = Camera.orbit(0, 0, 3.0, 40, 48, 48, target=(1.0, 0, 0))
    pix, _ = cam.project(posed)
    mask = np.zeros((48, 48), np.float32)
    ys, xs = np.mgrid[:48, :48] + 0.5
    c = pix.mean(0)
    rad = np.abs(pix - c).max()
    mask[(xs - c[0]) ** 2 + (ys - c[1]) ** 2 < rad**2] = 1
    img = np.full((48, 48, 3), 0.3, np.float32)
    rays = build_photo_rays(img, mask, cam, posed, inv, mask > 0, canon, 32, 0.05, 1, 1.0, 0)
    pts = rays.points[rays.valid]
    assert abs(float(pts[:, 0].mean())) < 0.05  # back near x = 0
    sigma = torch.where((rays.points.norm(dim=-1) < 0.3) & rays.valid, 200.0, 0.0)
    rgb, alpha = composite_rays(sigma, torch.ones(*sigma.shape, 3), rays.deltas)
    person = rays.label == 1
    assert alpha[person].mean() > 0.9
    assert (rays.label == 0).any() and alpha[rays.label == 0].mean() < 0.1
