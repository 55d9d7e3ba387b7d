"""The take-away mesh: its baked texture looks like the field it came from, and the OBJ set loads
back in trimesh with its texture."""

import numpy as np
import pytest
import torch
import trimesh

from pfavatar.avatar.exports import texture_fidelity, write_obj
from pfavatar.avatar.trainer import render_cameras
from pfavatar.nerf.bake import bake
from pfavatar.nerf.config import NerfConfig, OccupancyConfig, RenderConfig
from pfavatar.nerf.export import cell_size, extract_mesh
from pfavatar.nerf.occupancy import OccupancyGrid
from pfavatar.testing.standin import StandinField, gt_cameras


@pytest.fixture(scope="module")
def baked():
    """The striped stand-in figure's mesh, decimated to 5000 faces and baked into a 256 px atlas."""
    field = StandinField()
    v, f, _ = extract_mesh(field, 72, 20.0)
    return field, bake(field, v, f, size=256, max_faces=5000, inset=0.5 * cell_size(field, 72))


def test_texture_matches_the_fields_own_renders(baked):
    field, mesh = baked
    assert len(mesh.faces) <= 5100 and mesh.uv.min() >= 0 and mesh.uv.max() <= 1
    assert np.abs(np.linalg.norm(mesh.normals, axis=1) - 1).max() < 1e-5  # glTF wants unit normals
    occupancy = OccupancyGrid(OccupancyConfig(resolution=48, threshold=0.1, dilation=2), field=field)
    occupancy.fill_from_field(field, samples_per_cell=1, generator=torch.Generator().manual_seed(0))
    cams = gt_cameras(96)
    views = render_cameras(field, occupancy, cams, NerfConfig(render=RenderConfig(step_size=0.005, max_steps=1024)))
    score = texture_fidelity(mesh, cams, views)
    assert score["psnr"] >= 25.0, score
    # a texture that lost its charts' placement (a shuffled atlas) fails the same measure
    shuffled = np.random.default_rng(0).permutation(mesh.texture.reshape(-1, 3)).reshape(mesh.texture.shape)
    broken = texture_fidelity(type(mesh)(mesh.vertices, mesh.faces, mesh.uv, mesh.normals, shuffled), cams, views)
    assert broken["psnr_union"] < score["psnr_union"] - 3, (broken, score)


def test_obj_loads_back_with_its_texture(baked, tmp_path):
    _, mesh = baked
    files = write_obj(tmp_path, mesh)
    assert files == ["avatar.obj", "avatar.mtl", "avatar_texture.png"]
    loaded = trimesh.load(tmp_path / "avatar.obj", process=False)
    assert len(loaded.faces) == len(mesh.faces)
    image = np.asarray(loaded.visual.material.image.convert("RGB"))
    assert image.shape == mesh.texture.shape
    # the colour trimesh samples at each vertex's UV is the texture's colour there
    colours = loaded.visual.to_color().vertex_colors[:, :3].astype(np.float32) / 255
    px = np.clip((mesh.uv * 256).astype(int), 0, 255)
    expected = mesh.texture[px[:, 1], px[:, 0]]
    order = np.lexsort(np.asarray(loaded.vertices).T), np.lexsort(mesh.vertices.T)
    assert np.median(np.abs(colours[order[0]] - expected[order[1]])) < 0.05
