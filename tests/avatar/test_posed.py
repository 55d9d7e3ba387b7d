"""Posed rendering of the canonical field: identity at the canonical pose, exact round trip, no tearing."""

import numpy as np
import pytest
import torch
from scipy import ndimage

from pfavatar.avatar.posed import PosedField, PosedRenderConfig, posed_avatar
from pfavatar.body.camera import Camera
from pfavatar.body.posed_space import PosedSpace
from pfavatar.body.poses import pose_from_angles
from pfavatar.body.raster import rasterize
from pfavatar.evaluate.metrics import mask_iou, psnr
from pfavatar.nerf.config import FieldConfig, HashGridConfig, MeshPriorConfig, OccupancyConfig, RenderConfig
from pfavatar.nerf.field import AvatarField
from pfavatar.nerf.occupancy import OccupancyGrid
from pfavatar.nerf.render import render

RENDER = RenderConfig(step_size=0.01)
BENT = {"l_elbow": 120.0, "l_shoulder": (0.0, 0.0, -20.0), "r_elbow": 90.0, "l_knee": 60.0}


@pytest.fixture(scope="module")
def body_avatar(body):
    """An untrained field whose density is the body mesh prior, with the body's colours baked in."""
    torch.manual_seed(0)
    cfg = FieldConfig(hash_grid=HashGridConfig(n_levels=6, log2_table_size=12, max_resolution=128), hidden_dim=16,
                      mesh_prior=MeshPriorConfig(grid_resolution=64, shell_width=0.01))
    field = AvatarField(cfg)
    field.init_from_mesh(body.vertices.numpy(), body.faces.numpy())
    occ = OccupancyGrid(OccupancyConfig(resolution=48), field=field)
    occ.update(field)
    return field, occ


def _camera(body, size=64, az=20.0):
    top = float(body.vertices[:, 1].max())
    return Camera.orbit(az, 5.0, 3.0, 40.0, size, size, target=(0.0, 0.5 * top, 0.0))


def test_canonical_pose_reproduces_the_canonical_render(body, body_avatar):
    field, occ = body_avatar
    cam = _camera(body)
    with torch.no_grad():
        canon = render(field, occ, cam, torch.ones(3), RENDER)
        pf, pocc = posed_avatar(field, occ, body, body.zero_pose(), PosedRenderConfig())
        posed = render(pf, pocc, cam, torch.ones(3), RENDER)
        dense = render(pf, None, cam, torch.ones(3), RENDER)
    assert psnr(posed["rgb"].numpy(), canon["rgb"].numpy()) > 35.0
    assert mask_iou(posed["opacity"].numpy(), canon["opacity"].numpy()) > 0.98
    # posed-space occupancy skips most candidates and changes nothing
    assert posed["occupied_per_ray"] < 0.5 * dense["occupied_per_ray"]
    assert psnr(posed["rgb"].numpy(), dense["rgb"].numpy()) > 40.0


def test_forward_skinned_points_map_back(body):
    pose = pose_from_angles(body, BENT)
    space = PosedSpace.of(body, pose, 0.08)
    rng = np.random.default_rng(0)
    v = body.vertices.numpy().astype(np.float64)
    canon = v[rng.integers(0, len(v), 5000)] + rng.normal(scale=0.01, size=(5000, 3))
    posed = space.skin(canon)
    assert np.linalg.norm(posed - canon, axis=1).max() > 0.2  # the pose really moves points
    m = space.to_canonical(posed)
    err = np.linalg.norm(m.apply(posed) - canon, axis=1)
    assert m.valid.mean() > 0.99
    assert np.median(err[m.valid]) < 1e-4 and np.quantile(err[m.valid], 0.99) < 5e-3
    far = space.to_canonical(posed + np.array([0.0, 0.0, 1.0]))  # a metre in front of the body: empty
    assert not far.valid.any()


def test_bent_elbow_renders_without_tearing(body, body_avatar, tmp_path):
    """The posed render covers the posed body's silhouette in one piece (a tear shows as gaps or islands)."""
    field, occ = body_avatar
    pose = pose_from_angles(body, BENT)
    cam = _camera(body, 96, az=0.0)
    with torch.no_grad():
        canon = render(field, occ, cam, torch.ones(3), RENDER)
        pf, pocc = posed_avatar(field, occ, body, pose, PosedRenderConfig())
        out = render(pf, pocc, cam, torch.ones(3), RENDER)
    alpha = out["opacity"].numpy()
    truth = rasterize(cam, body.pose(pose).vertices, body.faces).mask.numpy().astype(np.float32)
    canon_truth = rasterize(cam, body.vertices, body.faces).mask.numpy().astype(np.float32)
    # the prior's soft shell makes the field fatter than the mesh: posing must keep that agreement
    assert mask_iou(alpha, truth) > mask_iou(canon["opacity"].numpy(), canon_truth) - 0.05
    _, islands = ndimage.label(alpha > 0.5)
    assert islands == 1
    holes = ndimage.binary_fill_holes(alpha > 0.5) & ~(alpha > 0.5)
    assert holes.sum() <= 2
    assert isinstance(pf, PosedField) and pf.normals(torch.tensor([[0.0, 1.0, 0.0]])).shape == (1, 3)
