import numpy as np
import torch

from pfavatar.body.camera import Camera
from pfavatar.body.raster import rasterize, render_mesh


def _quad(z=0.0):
    v = torch.tensor([[-1, -1, z], [1, -1, z], [1, 1, z], [-1, 1, z]], dtype=torch.float32)
    f = torch.tensor([[0, 1, 2], [0, 2, 3]])
    return v, f


def test_square_covers_expected_pixels_and_depth():
    v, f = _quad()
    cam = Camera.orbit(0, 0, 4.0, 60, 64, 64)  # camera on +Z looking at the origin
    frags = rasterize(cam, v, f)
    # projected half-size: f * 1 / 4, f = 32 / tan(30 deg)
    half = 32 / np.tan(np.radians(30)) / 4
    assert abs(frags.mask.sum().item() - (2 * half) ** 2) < 4 * 2 * half
    assert torch.allclose(frags.depth[frags.mask], torch.tensor(4.0), atol=1e-4)


def test_nearer_surface_wins_and_normals_face_camera():
    v1, f1 = _quad(0.0)
    v2, f2 = _quad(0.5)
    v2 = v2 * torch.tensor([0.5, 0.5, 1.0])
    verts = torch.cat([v1, v2])
    faces = torch.cat([f1, f2 + 4])
    colours = torch.cat([torch.zeros(4, 3), torch.ones(4, 3)])
    cam = Camera.orbit(0, 0, 4.0, 60, 64, 64)
    r = render_mesh(cam, verts, faces, vertex_colors=colours, light=None, background=(0.5, 0.5, 0.5))
    assert np.allclose(r.rgb[32, 32], 1.0)  # the nearer small white square in the middle
    assert np.allclose(r.rgb[32, 21], 0.0)  # the far black one around it
    assert np.allclose(r.rgb[1, 1], 0.5) and r.alpha[1, 1] == 0
    assert abs(r.depth[32, 32] - 3.5) < 1e-3
    assert r.normals[32, 32, 2] > 0.99  # counter-clockwise seen from +Z: normal toward the camera


def test_supersampling_gives_soft_alpha_edges():
    v, f = _quad()
    c, s = np.cos(0.5), np.sin(0.5)  # a tilted square: its edges cross pixels partially
    v = v @ torch.tensor([[c, s, 0], [-s, c, 0], [0, 0, 1]], dtype=torch.float32)
    cam = Camera.orbit(0, 0, 4.0, 60, 64, 64)
    hard = render_mesh(cam, v, f, supersample=1)
    soft = render_mesh(cam, v, f, supersample=2)
    assert set(np.unique(hard.alpha)) <= {0.0, 1.0}
    partial = (soft.alpha > 0) & (soft.alpha < 1)
    assert partial.sum() > 40
    assert abs(soft.alpha.sum() - hard.alpha.sum()) < 0.05 * hard.alpha.sum()
