"""Posed rendering benchmark: the finished avatar in a pose vs its canonical render, same camera and size.

Prints seconds and frames per second of the canonical render and of posed renders (canonical
pose, a walk pose, a bent elbow), the overhead ratio (posed / canonical), field evaluations per
ray, and the PSNR of the canonical-pose render against the canonical one. Saves the renders.

    .venv/bin/python benchmarks/posed_render.py [--avatar results/avatar/demo] [--size 512] [--out benchmarks/out/posed]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from pfavatar.avatar.saved import load_avatar
from pfavatar.io.images import write_png
from pfavatar.avatar.posed import PosedRenderConfig, posed_avatar
from pfavatar.body.camera import Camera
from pfavatar.body.poses import pose_from_angles, walk_pose
from pfavatar.evaluate.metrics import psnr
from pfavatar.nerf.config import RenderConfig
from pfavatar.nerf.render import render


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--avatar", default="results/avatar/demo")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--out", default="benchmarks/out/posed")
    args = ap.parse_args()
    torch.set_num_threads(2)
    avatar = load_avatar(Path(args.avatar))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    top = float(avatar.body.vertices[:, 1].max())
    cam = Camera.orbit(20.0, 5.0, 3.0, 40.0, args.size, args.size, target=(0.0, 0.5 * top, 0.0))
    bg = torch.ones(3)
    cfg = RenderConfig()  # the configured renderer (nerf.render defaults)
    with torch.no_grad():
        render(avatar.field, avatar.occupancy, cam.resized(32, 32), bg, cfg)  # warm-up
        canon, t_canon = timed(lambda: render(avatar.field, avatar.occupancy, cam, bg, cfg))
    write_png(out / "canonical.png", canon["rgb"].numpy())
    print(f"canonical {args.size} px: {t_canon:.2f} s ({1 / t_canon:.2f} fps), evaluations/ray {canon['evaluated_per_ray']:.2f}")
    poses = {
        "canonical_pose": avatar.body.zero_pose(),
        "walk": walk_pose(avatar.body, 0.25),
        "bent_elbow": pose_from_angles(avatar.body, {"l_elbow": 120.0, "l_shoulder": (0.0, 0.0, -20.0), "r_elbow": 90.0}),
    }
    for name, pose in poses.items():
        with torch.no_grad():
            (field, occ), t_setup = timed(lambda: posed_avatar(avatar.field, avatar.occupancy, avatar.body, pose, PosedRenderConfig()))
            img, t_render = timed(lambda: render(field, occ, cam, bg, cfg))
        total = t_setup + t_render
        write_png(out / f"{name}.png", img["rgb"].numpy())
        extra = ""
        if name == "canonical_pose":
            extra = f"  PSNR vs canonical render {psnr(img['rgb'].numpy(), canon['rgb'].numpy()):.1f} dB"
        print(f"{name:15s} {args.size} px: {total:.2f} s ({1 / total:.2f} fps; setup {t_setup:.2f} s), "
              f"overhead {total / t_canon:.2f}x, evaluations/ray {img['evaluated_per_ray']:.2f}, "
              f"posed occupancy {occ.occupied_fraction():.1%}{extra}")
    print(f"renders in {out}")


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
