"""Field: mesh-initialized density, activations, occupancy updates, checkpoints without training state."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
import trimesh

from pfavatar.errors import InputError
from pfavatar.nerf.checkpoint import load_field, save_field
from pfavatar.nerf.config import MeshPriorConfig, OccupancyConfig
from pfavatar.nerf.field import AvatarField, trunc_exp
from pfavatar.nerf.occupancy import OccupancyGrid
from pfavatar.nerf.render import render


def box_field(small_cfg, activation="trunc_exp"):
    box = trimesh.creation.box((0.4, 1.0, 0.3))
    box.apply_translation([0.0, 0.5, 0.0])
    cfg = replace(small_cfg.field, density_activation=activation,
                  mesh_prior=MeshPriorConfig(shell_width=0.01, surface_offset=0.0, grid_resolution=48))
    field = AvatarField(cfg)
    field.init_from_mesh(box.vertices, box.faces)
    return field


@pytest.mark.parametrize("activation", ["trunc_exp", "softplus"])
def test_init_from_mesh_makes_the_inside_dense_with_a_smooth_shell(small_cfg, activation):
    field = box_field(small_cfg, activation)
    assert torch.allclose(field.bbox_min, torch.tensor([-0.32, -0.12, -0.27]), atol=1e-5)
    prior = field.cfg.mesh_prior
    x = torch.tensor([[0.0, 0.5, 0.0], [0.0, 0.5, 0.13], [0.0, 0.5, 0.15], [0.0, 0.5, 0.17], [0.0, 0.5, 0.26]])
    with torch.no_grad():
        sigma = field.density(x)
    assert sigma[0] > 0.5 * prior.sigma_inside  # deep inside: dense
    assert sigma[0] > sigma[1] > sigma[2] > sigma[3] > sigma[4]  # decreasing through the shell
    assert 0.2 * prior.sigma_inside < sigma[2] < 0.8 * prior.sigma_inside  # surface: about half
    assert sigma[4] < 0.02  # 11 shell widths outside: nearly empty
    assert field.density(torch.tensor([[0.0, 3.0, 0.0]])).item() == 0.0  # outside the bbox


def test_trunc_exp_is_exp_with_clamped_gradient():
    x = torch.tensor([0.0, 2.0, 30.0], requires_grad=True)
    y = trunc_exp(x)
    assert torch.allclose(y, torch.exp(x.detach()))
    (g,) = torch.autograd.grad(y.sum(), x)
    assert torch.allclose(g, torch.exp(torch.tensor([0.0, 2.0, 15.0])))


def test_occupancy_update_follows_the_density(small_cfg):
    field = box_field(small_cfg)
    occ = OccupancyGrid(OccupancyConfig(resolution=32, dilation=0, decay=0.5), field=field)
    assert occ.occupied_fraction() == 1.0  # before any update nothing is culled
    occ.fill_from_field(field, samples_per_cell=2, generator=torch.Generator().manual_seed(0))
    inside = torch.tensor([[0.0, 0.5, 0.0]])
    outside = torch.tensor([[0.0, 0.5, 0.24]])
    assert occ.occupied_at(inside).item() and not occ.occupied_at(outside).item()
    assert 0.1 < occ.occupied_fraction() < 0.7
    moved = trimesh.creation.box((0.4, 1.0, 0.1))  # the body thins to z in [-0.05, 0.05] + moves to z = 0.2
    moved.apply_translation([0.0, 0.5, 0.2])
    field.init_from_mesh(moved.vertices, moved.faces, fit_bbox=False)
    for step in range(12):  # EMA decays the old cells, the new ones light up
        occ.update(field, step=step, generator=torch.Generator().manual_seed(step))
    assert occ.occupied_at(outside).item() and not occ.occupied_at(inside).item()


def test_checkpoint_round_trip_renders_identically(tmp_path, body_field):
    from pfavatar.body.camera import Camera

    field, occ = body_field
    with torch.no_grad():
        field.encoding.table.uniform_(-0.5, 0.5)
    path = tmp_path / "ckpt" / "field.safetensors"
    save_field(path, field, occ, extra={"step": 3})
    assert path.is_file() and path.with_suffix(".json").is_file()
    loaded, loaded_occ = load_field(path)
    cam = Camera.orbit(45, 0, 3.0, 40.0, 24, 24, target=(0, 0.88, 0))
    with torch.no_grad():
        a, b = render(field, occ, cam), render(loaded, loaded_occ, cam)
    assert torch.equal(a["rgb"], b["rgb"]) and torch.equal(loaded_occ.occupied, occ.occupied)
    assert loaded.cfg == field.cfg and loaded.log_bias.shape == field.log_bias.shape


def test_load_field_names_the_bad_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_field(tmp_path / "missing.safetensors")
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"not safetensors")
    bad.with_suffix(".json").write_text('{"format": "pfavatar-nerf"}')
    with pytest.raises(InputError, match="bad.safetensors"):
        load_field(bad)


def test_config_yaml_documents_the_defaults():
    from pathlib import Path

    from pfavatar.workflow_config import load_yaml
    from pfavatar.nerf.config import NerfConfig
    from pfavatar.workflow_config import stage_config

    config = load_yaml(Path(__file__).resolve().parents[2] / "config" / "config.yaml")
    assert stage_config(config, "nerf") == NerfConfig()


def test_bf16_precision_computes_low_and_keeps_fp32_weights():
    from pfavatar.nerf.config import FieldConfig, HashGridConfig

    cfg = FieldConfig(hash_grid=HashGridConfig(n_levels=4, log2_table_size=12, max_resolution=64), hidden_dim=16)
    torch.manual_seed(0)
    ref = AvatarField(cfg)
    low = AvatarField(replace(cfg, precision="bf16"))
    low.load_state_dict(ref.state_dict())
    x = ref.bbox_min + torch.rand(512, 3, generator=torch.Generator().manual_seed(1)) * (ref.bbox_max - ref.bbox_min)
    (s_ref, c_ref), (s, c) = ref(x), low(x)
    assert s.dtype == c.dtype == torch.float32 and not torch.equal(c, c_ref)  # bf16 matmuls, fp32 results
    torch.testing.assert_close(c, c_ref, rtol=0, atol=2e-2)  # colours in [0, 1]
    torch.testing.assert_close(s, s_ref, rtol=5e-2, atol=0)  # densities: relative
    (s.sum() + c.sum()).backward()
    assert all(p.dtype == torch.float32 and p.grad is not None and p.grad.dtype == torch.float32 for p in low.parameters())


def test_an_untrained_field_renders_the_same_without_its_hash_lookups(body_field):
    """The untextured body's shortcut: a fresh table's +-1e-4 features change no pixel by 1e-3."""
    from pfavatar.body.camera import Camera
    from pfavatar.nerf.hashgrid import UntrainedGrid

    field, occ = body_field
    cam = Camera.orbit(30, 10, 3.0, 40.0, 32, 32, target=(0, 0.88, 0))
    with torch.no_grad():
        full = render(field, occ, cam)
        grid, field.encoding = field.encoding, UntrainedGrid(field.encoding.output_dim)
        short = render(field, occ, cam)
        field.encoding = grid
    assert full["opacity"].max() > 0.9  # the body is in the picture
    for key in ("rgb", "opacity", "depth"):
        assert (full[key] - short[key]).abs().max() < 1e-3, key


def test_the_surface_offset_puts_the_priors_silhouette_on_the_meshs(small_cfg):
    """A grazing ray crosses centimetres of the shell's outer half: without the offset the untrained
    field renders a limb wider than its mesh; moved in by a shell width, it renders the mesh's own."""
    from pfavatar.body.camera import Camera
    from pfavatar.body.raster import rasterize

    limb = trimesh.creation.cylinder(radius=0.06, height=0.8, sections=48)
    limb.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    limb.apply_translation([0.0, 0.5, 0.0])
    cam = Camera.orbit(0, 0, 1.2, 20.0, 160, 160, target=(0, 0.5, 0))  # 2.6 mm pixels
    truth = rasterize(cam, torch.tensor(limb.vertices, dtype=torch.float32), torch.tensor(limb.faces)).mask.numpy()
    areas = {}
    for offset in (0.0, 0.003):
        prior = MeshPriorConfig(shell_width=0.003, grid_resolution=128, surface_offset=offset)
        field = AvatarField(replace(small_cfg.field, mesh_prior=prior))
        field.init_from_mesh(limb.vertices, limb.faces)
        occ = OccupancyGrid(OccupancyConfig(), field=field)
        occ.update(field)
        with torch.no_grad():
            alpha = render(field, occ, cam, cfg=small_cfg.render)["opacity"].numpy() > 0.5
        areas[offset] = alpha.sum() / truth.sum()
    assert areas[0.0] > 1.03, areas  # the shell's outer half widens the silhouette
    assert abs(areas[0.003] - 1.0) < 0.015, areas
