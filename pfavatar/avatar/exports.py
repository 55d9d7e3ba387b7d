"""Files a user takes away from `avatar/<subject>`: the textured rigged GLB, VRM 1.0, OBJ + MTL + PNG.

All three share one textured mesh (`pfavatar.nerf.bake`). How faithful its texture is, is
measured where it matters: the mesh rendered unlit through the 4 GT-protocol cameras against
the NeRF's own renders of them (`exports.json`: PSNR over the whole image and over the union of
both silhouettes).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pfavatar.avatar.rigged import rigged_glb
from pfavatar.avatar.vrm import vrm_extension
from pfavatar.body.camera import Camera
from pfavatar.body.raster import render_mesh
from pfavatar.evaluate.metrics import psnr
from pfavatar.io.atomic import write_bytes, write_text
from pfavatar.io.images import write_png
from pfavatar.nerf.bake import TexturedMesh

OBJ_NAME = "avatar"


def write_obj(folder: Path, mesh: TexturedMesh, name: str = OBJ_NAME) -> list[str]:
    """<name>.obj + <name>.mtl + <name>_texture.png (OBJ's texture origin is bottom-left); returns the file names."""
    tex = f"{name}_texture.png"
    write_png(folder / tex, mesh.texture)
    write_text(folder / f"{name}.mtl", f"newmtl baked\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nd 1\nillum 1\nmap_Kd {tex}\n")
    lines = [f"mtllib {name}.mtl", f"o {name}"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in mesh.vertices]
    lines += [f"vt {u:.6f} {1.0 - v:.6f}" for u, v in mesh.uv]
    lines += [f"vn {x:.5f} {y:.5f} {z:.5f}" for x, y, z in mesh.normals]
    lines.append("usemtl baked")
    lines += [f"f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}" for a, b, c in mesh.faces.astype(np.int64) + 1]
    write_text(folder / f"{name}.obj", "\n".join(lines) + "\n")
    return [f"{name}.obj", f"{name}.mtl", tex]


def render_textured(mesh: TexturedMesh, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """The textured mesh through `camera`, unlit over white (antialiased): (rgb, alpha)."""
    uv = np.stack([mesh.uv[:, 0], 1.0 - mesh.uv[:, 1]], 1)  # the rasterizer samples with a bottom-left origin
    r = render_mesh(camera, mesh.vertices, mesh.faces.astype(np.int64), uv=uv, uv_faces=mesh.faces.astype(np.int64),
                    texture=mesh.texture, light=None, supersample=2)
    return r.rgb, r.alpha


def texture_fidelity(mesh: TexturedMesh, cameras: list[Camera], views: list[dict]) -> dict:
    """PSNR of the textured mesh against the NeRF's renders (`render_cameras` dicts) of the same cameras."""
    full, union = [], []
    for cam, view in zip(cameras, views):
        rgb, alpha = render_textured(mesh, cam)
        full.append(psnr(rgb, view["composite"]))
        union.append(psnr(rgb, view["composite"], (alpha > 0.5) | (view["alpha"] > 0.5)))
    return {"psnr": float(np.mean(full)), "psnr_union": float(np.mean(union)), "per_view_psnr_union": union}


def write_exports(folder: Path, mesh: TexturedMesh, body, motion, fps: float, name: str) -> list[str]:
    """avatar_rigged.glb (textured, skinned, walking), avatar.vrm (the same + VRMC_vrm) and the OBJ set; returns the file names."""
    write_bytes(folder / "avatar_rigged.glb", rigged_glb(mesh, body, motion, fps, name))
    write_bytes(folder / "avatar.vrm", rigged_glb(mesh, body, motion, fps, name, {"VRMC_vrm": vrm_extension(body, name)}))
    return ["avatar_rigged.glb", "avatar.vrm", *write_obj(folder, mesh)]
