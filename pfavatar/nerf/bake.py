"""A UV-textured copy of the avatar mesh: decimated, unwrapped by xatlas, its atlas baked from the NeRF.

Marching cubes gives a dense mesh whose look lives in vertex colours; tools that take an avatar
away (Blender, Unity, VRM platforms) expect a lighter mesh with a texture map. The mesh is
first reduced by quadric decimation (xatlas' chart search grows faster than linearly with the
face count), then xatlas cuts it into charts and packs them into one atlas; every texel a
triangle covers is a surface point whose colour is the field's, queried just inside the surface
like the vertex colours (`surface_colors`). Texels outside every chart take their neighbours'
colour (a few rings of dilation) so bilinear filtering and mip-maps do not bleed background
into chart borders.

UVs follow glTF: (0, 0) is the image's top-left corner.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch

from pfavatar.body.raster import interpolate, rasterize_2d
from pfavatar.nerf.export import surface_colors

DILATE_RINGS = 8


@dataclass
class TexturedMesh:
    vertices: np.ndarray  # (V, 3) float32; vertices on chart seams are duplicated
    faces: np.ndarray  # (F, 3) uint32
    uv: np.ndarray  # (V, 2) float32, glTF convention (origin top-left)
    normals: np.ndarray  # (V, 3) float32 outward unit normals
    texture: np.ndarray  # (H, W, 3) float32 in [0, 1]


def decimate(vertices: np.ndarray, faces: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric decimation to at most about `max_faces` faces (unchanged when already below)."""
    if max_faces <= 0 or len(faces) <= max_faces:
        return np.asarray(vertices, np.float32), np.asarray(faces, np.int64)
    import fast_simplification

    v, f = fast_simplification.simplify(np.asarray(vertices, np.float32), np.asarray(faces, np.int32),
                                        target_reduction=1.0 - max_faces / len(faces))
    return np.asarray(v, np.float32), np.asarray(f, np.int64)


def unwrap(vertices: np.ndarray, faces: np.ndarray, size: int, padding: int = 2):
    """xatlas charts packed into a `size` px atlas -> (vertex index into `vertices` (V',), faces (F, 3), uv (V', 2))."""
    import xatlas

    atlas = xatlas.Atlas()
    atlas.add_mesh(np.ascontiguousarray(vertices, np.float32), np.ascontiguousarray(faces, np.uint32))
    pack = xatlas.PackOptions()
    pack.resolution, pack.padding, pack.bilinear = size, padding, True
    atlas.generate(xatlas.ChartOptions(), pack)
    vmapping, indices, uv = atlas[0]
    return np.asarray(vmapping, np.int64), np.asarray(indices, np.uint32), np.asarray(uv, np.float32)


def _clean(vertices: np.ndarray, faces: np.ndarray):
    """Without zero-area faces and the vertices they alone used (decimation leaves some), with unit
    vertex normals (glTF requires them)."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    normals = np.asarray(mesh.vertex_normals, np.float64)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(length > 1e-8, normals / np.maximum(length, 1e-8), [0.0, 1.0, 0.0])
    return np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.int64), normals.astype(np.float32)


def bake(field, vertices: np.ndarray, faces: np.ndarray, *, size: int, max_faces: int, inset: float) -> TexturedMesh:
    """The textured mesh of an (outward-wound) avatar mesh: decimated, unwrapped, baked from `field`."""
    v, f, normals = _clean(*decimate(vertices, faces, max_faces))
    vmap, tri, uv = unwrap(v, f, size)
    v, normals = v[vmap], normals[vmap]
    frags = rasterize_2d(torch.from_numpy(uv * size), torch.ones(len(uv)), torch.from_numpy(tri.astype(np.int64)), size, size)
    mask = frags.mask
    faces_t = torch.from_numpy(tri.astype(np.int64))
    points = interpolate(frags, faces_t, torch.from_numpy(v))[mask].numpy()
    n = interpolate(frags, faces_t, torch.from_numpy(normals))[mask]
    n = torch.nn.functional.normalize(n, dim=-1).numpy()
    texture = np.zeros((size, size, 3), np.float32)
    texture[mask.numpy()] = surface_colors(field, points, n, inset)
    return TexturedMesh(v, tri, uv, normals, dilate(texture, mask.numpy()))


def dilate(texture: np.ndarray, filled: np.ndarray, rings: int = DILATE_RINGS) -> np.ndarray:
    """Grow the filled texels outward by `rings` (mean of the filled 8-neighbours); the rest gets the mean colour."""
    tex, have = texture.copy(), filled.astype(np.float32)
    kernel = np.ones((3, 3), np.float32)
    for _ in range(rings):
        count = cv2.filter2D(have, -1, kernel, borderType=cv2.BORDER_CONSTANT)
        total = cv2.filter2D(tex * have[..., None], -1, kernel, borderType=cv2.BORDER_CONSTANT)
        grow = (have == 0) & (count > 0)
        tex[grow] = total[grow] / count[grow][:, None]
        have[grow] = 1.0
    if filled.any():
        tex[have == 0] = texture[filled].mean(0)
    return tex
