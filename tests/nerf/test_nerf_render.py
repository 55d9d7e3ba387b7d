"""Volume renderer: closed-form transmittance, occupancy never culls, chunking, background, gradients."""

from __future__ import annotations

import math

import pytest
import torch
from torch import nn

from pfavatar.body.camera import Camera
from pfavatar.nerf.config import RenderConfig
from pfavatar.nerf.render import render, render_rays


class Slabs(nn.Module):
    """Constant-density slabs along z, each with its own colour, in the box [-1, 1]^2 x [0, 1]."""

    def __init__(self, slabs):
        super().__init__()
        self.slabs = slabs  # [(z0, z1, sigma, (r, g, b)), ...]
        self.register_buffer("bbox_min", torch.tensor([-1.0, -1.0, 0.0]))
        self.register_buffer("bbox_max", torch.tensor([1.0, 1.0, 1.0]))

    def forward(self, x):
        sigma = torch.zeros(len(x))
        rgb = torch.zeros(len(x), 3)
        for z0, z1, s, c in self.slabs:
            inside = (x[:, 2] >= z0) & (x[:, 2] < z1)
            sigma = torch.where(inside, torch.full_like(sigma, s), sigma)
            rgb = torch.where(inside[:, None], torch.tensor(c), rgb)
        return sigma, rgb

    def density(self, x):
        return self(x)[0]


def axial_rays(n=16):
    o = torch.stack([torch.linspace(-0.5, 0.5, n), torch.zeros(n), torch.full((n,), -1.0)], -1)
    d = torch.tensor([0.0, 0.0, 1.0]).expand(n, 3)
    return o, d


@pytest.mark.parametrize("sigma", [1.0, 5.0, 20.0])
def test_slab_opacity_is_closed_form(sigma):
    d = 0.2
    field = Slabs([(0.3, 0.3 + d, sigma, (1.0, 0.0, 0.0))])
    o, dirs = axial_rays()
    cfg = RenderConfig(step_size=0.01, early_stop_transmittance=0.0)
    out = render_rays(field, None, o, dirs, cfg=cfg)
    expected = 1 - math.exp(-sigma * d)
    assert torch.allclose(out["opacity"], torch.full((16,), expected), atol=1e-5)
    assert torch.allclose(out["rgb"][:, 0], out["opacity"], atol=1e-5)  # premultiplied over black
    # jittered (stratified) sampling stays within one step's worth of optical depth
    out = render_rays(field, None, o, dirs, cfg=cfg, generator=torch.Generator().manual_seed(0))
    assert (out["opacity"] - expected).abs().max() <= math.exp(-sigma * (d - 0.01)) - math.exp(-sigma * d) + 1e-6


def test_front_slab_occludes_back_slab_and_depth():
    field = Slabs([(0.2, 0.3, 30.0, (1.0, 0.0, 0.0)), (0.6, 0.7, 30.0, (0.0, 0.0, 1.0))])
    o, d = axial_rays(4)
    cfg = RenderConfig(step_size=0.005, early_stop_transmittance=0.0)
    out = render_rays(field, None, o, d, bg_color=torch.tensor([0.0, 1.0, 0.0]), cfg=cfg)
    a = 1 - math.exp(-3.0)  # each slab: sigma * thickness = 3
    assert torch.allclose(out["rgb"][:, 0], torch.full((4,), a), atol=1e-4)
    assert torch.allclose(out["rgb"][:, 2], torch.full((4,), (1 - a) * a), atol=1e-4)
    assert torch.allclose(out["rgb"][:, 1], torch.full((4,), (1 - a) ** 2), atol=1e-4)  # background shows through
    # expected depth (origin at z = -1): integral of t w(t) over both slabs, closed form
    def moment(z0, z1, s, t_before):
        t0, t1 = z0 + 1, z1 + 1
        f = lambda t: -math.exp(-s * (t - t0)) * (t + 1 / s)  # antiderivative of t s exp(-s (t - t0))
        return t_before * (f(t1) - f(t0))
    depth = moment(0.2, 0.3, 30.0, 1.0) + moment(0.6, 0.7, 30.0, 1 - a)
    assert torch.allclose(out["depth"], torch.full((4,), depth), atol=2e-3)


def test_early_termination_changes_nothing_visible():
    field = Slabs([(0.2, 0.5, 50.0, (1.0, 0.5, 0.0)), (0.6, 0.9, 50.0, (0.0, 0.0, 1.0))])
    o, d = axial_rays()
    full = render_rays(field, None, o, d, cfg=RenderConfig(early_stop_transmittance=0.0))
    ert = render_rays(field, None, o, d, cfg=RenderConfig(early_stop_transmittance=1e-3, march_block=4))
    assert (full["rgb"] - ert["rgb"]).abs().max() < 2e-3
    assert ert["samples_per_ray"] < 0.5 * full["samples_per_ray"]


def camera(size=48, az=30.0):
    return Camera.orbit(az, 10.0, 3.0, 40.0, size, size, target=(0.0, 0.88, 0.0))


def test_occupancy_grid_never_culls_occupied_space(body_field):
    field, occ = body_field
    bg = torch.tensor([1.0, 1.0, 1.0])
    with torch.no_grad():
        for az in (0.0, 90.0, 215.0):
            dense = render(field, None, camera(48, az), bg, RenderConfig(early_stop_transmittance=0.0))
            fast = render(field, occ, camera(48, az), bg)
            diff = (dense["rgb"] - fast["rgb"]).abs()
            assert diff.max() < 0.02 and diff.mean() < 1e-3
            assert (dense["opacity"] - fast["opacity"]).abs().max() < 0.02
            assert fast["evaluated_per_ray"] * 3 < dense["evaluated_per_ray"]


def test_chunking_and_resolution_independent(body_field):
    field, occ = body_field
    with torch.no_grad():
        a = render(field, occ, camera(40), cfg=RenderConfig(chunk_rays=1 << 15))
        b = render(field, occ, camera(40), cfg=RenderConfig(chunk_rays=97))
    assert torch.allclose(a["rgb"], b["rgb"], atol=1e-6) and torch.allclose(a["depth"], b["depth"], atol=1e-5)
    wide = render(field, occ, Camera.orbit(0, 0, 3.0, 40.0, 37, 23, target=(0, 0.88, 0)))
    assert wide["rgb"].shape == (23, 37, 3) and wide["opacity"].shape == (23, 37)


def test_background_composites_through_transparency(body_field):
    field, occ = body_field
    with torch.no_grad():
        black = render(field, occ, camera(32), torch.zeros(3))
        red = render(field, occ, camera(32), torch.tensor([1.0, 0.0, 0.0]))
    assert torch.allclose(red["rgb"][..., 0] - black["rgb"][..., 0], 1 - black["opacity"], atol=1e-5)
    assert black["opacity"].max() > 0.99 and black["opacity"].min() < 1e-3  # body in front of empty space


def test_gradients_reach_the_field_and_normals_point_outward(body_field):
    field, occ = body_field
    out = render(field, occ, camera(24), torch.ones(3), normals=True)
    out["rgb"].mean().backward()
    assert field.encoding.table.grad.abs().sum() > 0
    assert all(p.grad is not None for p in field.color_net.parameters())
    # front view: the body's normals face the camera (+Z) where opaque
    front = render(field, occ, camera(32, 0.0), normals=True)
    mask = front["opacity"] > 0.9
    n = front["normal"][mask] / front["normal"][mask].norm(dim=-1, keepdim=True)
    assert n[:, 2].mean() > 0.6
