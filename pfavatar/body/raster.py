"""A headless CPU mesh renderer in vectorized torch: RGB, alpha, depth and normals.

pip-only on purpose (no OpenGL, EGL or OSMesa, so a fresh CI machine renders exactly like a
workstation). Rasterization enumerates the (triangle, pixel-centre) pairs of every
triangle's bounding box in chunks, keeps the pairs inside the triangle, and resolves
visibility with a scatter-min z-buffer; barycentrics are perspective-correct. Supersampling
(`supersample=2`) antialiases edges and gives soft alpha. The same core rasterizes in UV
space to bake textures (`rasterize_2d`).

Conventions: camera of `pfavatar.body.camera` (OpenCV axes, pixel centres at +0.5); depth
is camera z in metres (0 where empty); normals are world-space unit vectors (0 where
empty); images are float32 HWC in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from pfavatar.body.camera import Camera

NEAR = 1e-3
PAIRS_PER_CHUNK = 1 << 21


@dataclass
class Fragments:
    """Per-pixel rasterization result at (H, W)."""

    face: torch.Tensor  # (H, W) long, -1 where empty
    bary: torch.Tensor  # (H, W, 3) perspective-correct barycentrics
    depth: torch.Tensor  # (H, W) camera z (0 where empty)

    @property
    def mask(self) -> torch.Tensor:
        return self.face >= 0


@dataclass
class Render:
    rgb: np.ndarray  # (H, W, 3) float32, composited over the background
    alpha: np.ndarray  # (H, W) float32 coverage
    depth: np.ndarray  # (H, W) float32 metres, 0 where empty
    normals: np.ndarray  # (H, W, 3) float32 world normals, 0 where empty


def rasterize_2d(xy: torch.Tensor, z: torch.Tensor, faces: torch.Tensor, height: int, width: int) -> Fragments:
    """Rasterize triangles given pixel coordinates `xy` (N, 2) and depths `z` (N,) (> 0; smaller wins).

    Barycentrics are perspective-correct for z = camera depth; pass z = 1 for affine (UV) space.
    """
    xy, z = xy.float(), z.float()
    orig = torch.arange(len(faces))
    front = (z[faces] > NEAR).all(dim=1)
    faces, orig = faces[front], orig[front]
    tri = xy[faces]  # (F, 3, 2)
    lo = torch.ceil(tri.amin(1) - 0.5).clamp(min=0)
    hi = torch.floor(tri.amax(1) - 0.5)
    hi[:, 0] = hi[:, 0].clamp(max=width - 1)
    hi[:, 1] = hi[:, 1].clamp(max=height - 1)
    n = (hi - lo + 1).clamp(min=0).long()
    count = n[:, 0] * n[:, 1]
    keep = count > 0
    faces, orig, tri, lo, n, count = faces[keep], orig[keep], tri[keep], lo[keep].long(), n[keep], count[keep]
    zbuf = torch.full((height * width,), float("inf"))
    best = torch.full((height * width,), -1, dtype=torch.long)
    bary_out = torch.zeros(height * width, 3)
    ends = torch.cumsum(count, 0)
    start = 0
    while start < len(faces):
        base = int(ends[start - 1]) if start > 0 else 0
        stop = int(torch.searchsorted(ends, base + PAIRS_PER_CHUNK, right=True))
        stop = max(stop, start + 1)
        sl = slice(start, stop)
        _raster_chunk(faces[sl], tri[sl], lo[sl], n[sl], count[sl], start, z, width, zbuf, best, bary_out)
        start = stop
    mask = best >= 0
    face_map = torch.full_like(best, -1)
    face_map[mask] = orig[best[mask]]
    depth = torch.where(mask, zbuf, torch.zeros_like(zbuf))
    return Fragments(face_map.view(height, width), bary_out.view(height, width, 3), depth.view(height, width))


def _raster_chunk(faces, tri, lo, n, count, offset, z, width, zbuf, best, bary_out) -> None:
    local = torch.repeat_interleave(torch.arange(len(faces)), count)
    first = torch.cumsum(count, 0) - count
    k = torch.arange(len(local)) - first[local]
    nx = n[local, 0]
    px = (lo[local, 0] + k % nx).float() + 0.5
    py = (lo[local, 1] + k // nx).float() + 0.5
    t = tri[local]
    (x0, y0), (x1, y1), (x2, y2) = t[:, 0].unbind(-1), t[:, 1].unbind(-1), t[:, 2].unbind(-1)
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    ok = area.abs() > 1e-12
    safe = torch.where(ok, area, torch.ones_like(area))
    w0 = ((x1 - px) * (y2 - py) - (x2 - px) * (y1 - py)) / safe
    w1 = ((x2 - px) * (y0 - py) - (x0 - px) * (y2 - py)) / safe
    w2 = 1 - w0 - w1
    inside = ok & (w0 >= -1e-6) & (w1 >= -1e-6) & (w2 >= -1e-6)
    if not inside.any():
        return
    local, px, py = local[inside], px[inside], py[inside]
    w = torch.stack([w0[inside], w1[inside], w2[inside]], -1)
    zf = z[faces[local]]  # (P, 3)
    inv = (w / zf).sum(-1)
    depth = 1.0 / inv
    bary = (w / zf) / inv[:, None]
    pix = py.long() * width + px.long()
    zbuf.scatter_reduce_(0, pix, depth, reduce="amin")
    win = depth <= zbuf[pix]
    gid = local[win] + offset
    pix_w = pix[win]
    best.scatter_reduce_(0, pix_w, gid, reduce="amax")
    sel = best[pix_w] == gid
    bary_out[pix_w[sel]] = bary[win][sel]


def rasterize(camera: Camera, vertices: torch.Tensor, faces: torch.Tensor) -> Fragments:
    """Rasterize a world-space mesh (vertices (V, 3), faces (F, 3)) into `camera`."""
    cam = camera.to_camera(torch.as_tensor(vertices, dtype=torch.float32))
    z = cam[:, 2]
    xy = (cam[:, :2] / z.clamp(min=NEAR)[:, None]) * torch.stack([camera.K[0, 0], camera.K[1, 1]]) + camera.K[:2, 2]
    return rasterize_2d(xy, z, torch.as_tensor(faces, dtype=torch.long), camera.height, camera.width)


def interpolate(frags: Fragments, faces: torch.Tensor, attributes: torch.Tensor) -> torch.Tensor:
    """Per-pixel attribute (H, W, C) from per-vertex `attributes` (V, C); zero where empty."""
    H, W = frags.face.shape
    out = torch.zeros(H, W, attributes.shape[-1], dtype=attributes.dtype)
    m = frags.mask
    tri = faces[frags.face[m]]  # (P, 3)
    out[m] = (attributes[tri] * frags.bary[m][..., None].to(attributes.dtype)).sum(1)
    return out


def vertex_normals(vertices: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """Area-weighted unit vertex normals (V, 3)."""
    v = vertices.float()
    fn = torch.linalg.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    n = torch.zeros_like(v).index_add_(0, faces.reshape(-1), fn.repeat_interleave(3, 0))
    return n / n.norm(dim=-1, keepdim=True).clamp(min=1e-12)


def sample_texture(texture: torch.Tensor, uv: torch.Tensor) -> torch.Tensor:
    """Bilinear lookup of an (Ht, Wt, C) texture at (..., 2) UVs (origin bottom-left) -> (..., C)."""
    grid = torch.stack([uv[..., 0] * 2 - 1, 1 - uv[..., 1] * 2], -1).reshape(1, 1, -1, 2).float()
    out = F.grid_sample(texture.permute(2, 0, 1)[None].float(), grid, mode="bilinear", align_corners=False)
    return out[0, :, 0].T.reshape(*uv.shape[:-1], texture.shape[-1])


@dataclass(frozen=True)
class Light:
    """Lambert + ambient lighting; `direction` points from the surface toward the light (world)."""

    direction: tuple[float, float, float] = (0.3, 0.6, 1.0)
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ambient: float = 0.45
    diffuse: float = 0.65


def render_mesh(
    camera: Camera,
    vertices,
    faces,
    vertex_colors=None,
    uv=None,
    uv_faces=None,
    texture=None,
    light: Light | None = Light(),
    background=(1.0, 1.0, 1.0),
    supersample: int = 1,
) -> Render:
    """Render a world-space mesh: colours from `vertex_colors` (V, 3) or a UV `texture` (Ht, Wt, 3)
    with `uv` (T, 2) + `uv_faces` (F, 3); grey if neither. `light=None` renders unlit colours.
    `background` is an RGB triple or an (H, W, 3) image."""
    vertices = torch.as_tensor(vertices, dtype=torch.float32)
    faces = torch.as_tensor(faces, dtype=torch.long)
    s = max(1, int(supersample))
    cam = camera.resized(camera.width * s, camera.height * s) if s > 1 else camera
    frags = rasterize(cam, vertices, faces)
    m = frags.mask
    normals = interpolate(frags, faces, vertex_normals(vertices, faces))
    normals = normals / normals.norm(dim=-1, keepdim=True).clamp(min=1e-12)
    if texture is not None:
        uvf = torch.as_tensor(uv_faces, dtype=torch.long)
        uv_pix = interpolate(frags, uvf, torch.as_tensor(uv, dtype=torch.float32))
        colour = torch.zeros_like(normals)
        colour[m] = sample_texture(torch.as_tensor(texture, dtype=torch.float32), uv_pix[m])
    elif vertex_colors is not None:
        colour = interpolate(frags, faces, torch.as_tensor(vertex_colors, dtype=torch.float32))
    else:
        colour = torch.full_like(normals, 0.7)
    if light is not None:
        colour = shade(colour, normals, cam, light)
    alpha = m.float()
    depth = frags.depth
    if s > 1:
        def pool(x):
            return F.avg_pool2d(x.permute(2, 0, 1)[None], s)[0].permute(1, 2, 0)

        colour = pool(colour * alpha[..., None])
        normals = pool(normals)
        depth_sum = pool((depth * alpha)[..., None])[..., 0]
        alpha = pool(alpha[..., None])[..., 0]
        colour = colour / alpha.clamp(min=1e-6)[..., None]
        depth = depth_sum / alpha.clamp(min=1e-6)
        normals = normals / normals.norm(dim=-1, keepdim=True).clamp(min=1e-12)
    bg = torch.as_tensor(np.asarray(background, dtype=np.float32))
    bg = bg.expand(camera.height, camera.width, 3) if bg.dim() == 1 else bg
    rgb = colour * alpha[..., None] + bg * (1 - alpha[..., None])
    empty = alpha <= 0
    normals[empty] = 0
    depth = torch.where(empty, torch.zeros_like(depth), depth)
    return Render(rgb.clamp(0, 1).numpy(), alpha.numpy(), depth.numpy(), normals.numpy())


def shade(colour: torch.Tensor, normals: torch.Tensor, camera: Camera, light: Light) -> torch.Tensor:
    """Two-sided Lambert shading (normals flipped toward the camera) + ambient."""
    H, W = normals.shape[:2]
    _, dirs = camera.rays()
    n = torch.where(((normals * dirs).sum(-1, keepdim=True) > 0), -normals, normals)
    ldir = torch.tensor(light.direction, dtype=torch.float32)
    ldir = ldir / ldir.norm()
    lam = (n * ldir).sum(-1, keepdim=True).clamp(min=0)
    return colour * (light.ambient + light.diffuse * lam) * torch.tensor(light.color)
