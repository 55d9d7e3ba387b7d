"""Outputs: GLB mesh with vertex colours loads back; turntable mp4 has its frames."""

from __future__ import annotations

import numpy as np
import torch
import trimesh

from pfavatar.nerf.config import ExportConfig, RenderConfig
from pfavatar.nerf.export import extract_mesh, orbit_cameras, write_glb, write_turntable


def test_glb_loads_back_with_vertices_and_colours(tmp_path, body_field):
    field, _ = body_field
    with torch.no_grad():  # a known colour: the colour MLP's output bias -> sigmoid(1.5)
        field.color_net[-1].weight.zero_()
        field.color_net[-1].bias.copy_(torch.tensor([1.5, -1.5, 0.0]))
    verts, faces, colors = extract_mesh(field, resolution=48, level=20.0)
    assert len(verts) > 500 and faces.max() < len(verts)
    expected = (torch.sigmoid(torch.tensor([1.5, -1.5, 0.0])) * 255 + 0.5).to(torch.uint8).numpy()
    assert (np.abs(colors[:, :3].astype(int) - expected).max()) <= 1
    # the extracted body is the stand-in figure: ~1.7 m tall, feet near y = 0
    assert abs(verts[:, 1].max() - verts[:, 1].min() - 1.71) < 0.06 and abs(verts[:, 1].min()) < 0.04
    path = tmp_path / "avatar.glb"
    write_glb(path, verts, faces, colors)
    scene = trimesh.load(path, force="scene")
    (mesh,) = scene.geometry.values()
    assert len(mesh.vertices) == len(verts) and len(mesh.faces) == len(faces)
    np.testing.assert_array_equal(mesh.visual.vertex_colors, colors)
    assert mesh.is_volume or mesh.volume > 0  # outward winding


def test_turntable_mp4(tmp_path, body_field):
    import imageio.v3 as iio

    field, occ = body_field
    cfg = ExportConfig(turntable_frames=6, turntable_size=32, turntable_fps=6)
    cams = orbit_cameras(field, 4, 16, cfg)
    assert float(cams[0].center[2]) > 2.5 and abs(float(cams[1].center[0]) - 3.0) < 0.5  # front (+Z), then +X
    path = tmp_path / "turntable.mp4"
    write_turntable(path, field, occ, cfg, RenderConfig(step_size=0.02))
    frames = iio.imread(path)
    assert frames.shape == (6, 32, 32, 3)
    assert frames[0].mean() < 250  # the body is visible on the white background
