"""What a user looks at: orbit renders, a turntable mp4, and a vertex-coloured GLB mesh.

The GLB is in the world convention (metres, +Y up, facing +Z), which is also glTF's, so any
standard viewer shows the avatar upright and facing the viewer.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import torch

from pfavatar.body.camera import Camera
from pfavatar.errors import PfavatarError
from pfavatar.io.atomic import atomic_path, write_bytes
from pfavatar.nerf.config import ExportConfig, RenderConfig
from pfavatar.nerf.field import grid_shape
from pfavatar.nerf.render import render

log = logging.getLogger(__name__)


def orbit_cameras(field, n: int, size: int, cfg: ExportConfig | None = None, start_deg: float = 0.0) -> list[Camera]:
    """`n` cameras evenly around the field's bbox centre (azimuth 0 = front, +Z), square `size` px."""
    cfg = cfg or ExportConfig()
    target = tuple(((field.bbox_min + field.bbox_max) / 2).tolist())
    return [
        Camera.orbit(start_deg + 360.0 * i / n, cfg.orbit_elevation_deg, cfg.orbit_radius, cfg.orbit_fov_deg, size, size, target)
        for i in range(n)
    ]


@torch.no_grad()
def render_views(field, occupancy, cameras, bg_color=(1.0, 1.0, 1.0), cfg: RenderConfig | None = None) -> list[dict]:
    """Render each camera; returns per view float32 numpy rgb (H, W, 3) and opacity (H, W)."""
    views = []
    for cam in cameras:
        out = render(field, occupancy, cam, bg_color=torch.tensor(bg_color), cfg=cfg)
        views.append({"rgb": out["rgb"].clamp(0, 1).cpu().numpy(), "opacity": out["opacity"].clamp(0, 1).cpu().numpy()})
    return views


def write_video(path: str | Path, frames: list[np.ndarray], fps: int) -> None:
    """Frames (H, W, 3) float in [0, 1] -> H.264 mp4 (yuv420p, plays everywhere), written atomically."""
    import imageio.v2 as imageio

    with atomic_path(path) as tmp:
        writer = imageio.get_writer(str(tmp), format="FFMPEG", fps=fps, codec="libx264", quality=8,
                                    pixelformat="yuv420p", macro_block_size=1)
        try:
            for f in frames:
                writer.append_data((np.clip(f, 0, 1) * 255 + 0.5).astype(np.uint8))
        finally:
            writer.close()


def write_turntable(path, field, occupancy, cfg: ExportConfig | None = None, render_cfg: RenderConfig | None = None,
                    bg_color=(1.0, 1.0, 1.0)) -> None:
    """One revolution of orbit renders as an mp4."""
    cfg = cfg or ExportConfig()
    size = cfg.turntable_size + cfg.turntable_size % 2  # H.264 needs even sizes
    cams = orbit_cameras(field, cfg.turntable_frames, size, cfg)
    frames = [v["rgb"] for v in render_views(field, occupancy, cams, bg_color, render_cfg)]
    write_video(path, frames, cfg.turntable_fps)


def cell_size(field, resolution: int) -> float:
    """Edge of the smallest marching-cubes cell at `resolution` (the colour query's inset)."""
    lo, hi = field.bbox_min.cpu().double().numpy(), field.bbox_max.cpu().double().numpy()
    return float(((hi - lo) / (np.array(grid_shape(lo, hi, resolution)) - 1)).min())


@torch.no_grad()
def surface_colors(field, points: np.ndarray, normals: np.ndarray, inset: float, chunk: int = 1 << 16) -> np.ndarray:
    """The field's colour (N, 3) float32 in [0, 1] at surface points, queried `inset` metres inside
    along the outward `normals`: the rendered colour of a surface comes from just behind it."""
    q = torch.tensor(np.asarray(points) - np.asarray(normals) * inset, dtype=torch.float32)
    dev = field.bbox_min.device
    rgb = torch.cat([field(q[i : i + chunk].to(dev))[1].float().cpu() for i in range(0, len(q), chunk)]) if len(q) else torch.zeros(0, 3)
    return np.clip(rgb.numpy(), 0, 1)


@torch.no_grad()
def extract_mesh(field, resolution: int = 192, level: float = 20.0, chunk: int = 1 << 16):
    """Marching cubes on the density over the bbox -> (vertices (V, 3), faces (F, 3), colours (V, 4) uint8).

    Faces are oriented outward; vertex colours are the field's colour half a cell inside the
    surface (`surface_colors`).
    """
    import trimesh
    from skimage.measure import marching_cubes

    lo, hi = field.bbox_min.cpu().double().numpy(), field.bbox_max.cpu().double().numpy()
    shape = grid_shape(lo, hi, resolution)
    axes = [np.linspace(lo[d], hi[d], shape[d]) for d in range(3)]
    pts = torch.tensor(np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3), dtype=torch.float32)
    dev = field.bbox_min.device
    dens = torch.cat([field.density(pts[i : i + chunk].to(dev)).float().cpu() for i in range(0, len(pts), chunk)])
    vol = dens.reshape(shape).numpy()
    if not vol.min() < level < vol.max():
        raise PfavatarError(f"mesh extraction: density never crosses level {level} (range {vol.min():.3g}..{vol.max():.3g})")
    spacing = (hi - lo) / (np.array(shape) - 1)
    verts, faces, _, _ = marching_cubes(vol, level=level, spacing=tuple(spacing))
    mesh = trimesh.Trimesh(verts + lo, faces, process=False)
    if mesh.volume < 0:  # density is high inside: make the winding outward
        mesh.invert()
    rgb = surface_colors(field, mesh.vertices, mesh.vertex_normals, 0.5 * cell_size(field, resolution), chunk)
    colors = np.concatenate([(rgb * 255 + 0.5).astype(np.uint8), np.full((len(rgb), 1), 255, np.uint8)], 1)
    return np.asarray(mesh.vertices, dtype=np.float32), np.asarray(mesh.faces, dtype=np.int64), colors


def write_glb(path, vertices, faces, colors) -> None:
    """A vertex-coloured triangle mesh as binary glTF, written atomically."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, vertex_colors=colors, process=False)
    write_bytes(path, mesh.export(file_type="glb"))
    log.info("wrote %s (%d vertices, %d faces)", path, len(vertices), len(faces))
