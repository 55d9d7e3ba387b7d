"""NeRF benchmark: fit a field to the stand-in figure's 4 GT views, then measure rendering.

Prints: PSNR reached and its step count; rays/s, samples/ray and field evaluations/ray rendering
the trained field at 128 and 512 px (CPU, and CUDA when available); the occupancy grid + early
termination gain against dense sampling at equal image quality (PSNR of fast vs dense render);
seconds per differentiable training render (forward + backward) at 64 and 128 px.

    .venv/bin/python benchmarks/nerf_render.py [--steps 300] [--export benchmarks/out/nerf]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import torch


from pfavatar.nerf.config import NerfConfig
from pfavatar.nerf.field import AvatarField
from pfavatar.evaluate.metrics import psnr
from pfavatar.testing.view_fit import fit_views, view_psnrs
from pfavatar.nerf.occupancy import OccupancyGrid
from pfavatar.nerf.render import render
from pfavatar.testing.standin import StandinField, gt_cameras, gt_views


def timed(fn, device):
    if device == "cuda":
        torch.cuda.synchronize()
    t = time.perf_counter()
    out = fn()
    if device == "cuda":
        torch.cuda.synchronize()
    return out, time.perf_counter() - t


def bench_device(field, occ, cfg: NerfConfig, device: str) -> None:
    field, occ = field.to(device), occ.to(device)
    bg = torch.ones(3, device=device)
    dense_cfg = replace(cfg.render, early_stop_transmittance=0.0)
    print(f"\n[{device}] rendering the trained field (front view, 30 deg azimuth)")
    for size in (128, 512):
        cam = gt_cameras(size, azimuths=(30,))[0]
        with torch.no_grad():
            render(field, occ, gt_cameras(32)[0], bg, cfg.render)  # warm-up
            fast, t_fast = timed(lambda: render(field, occ, cam, bg, cfg.render), device)
            dense, t_dense = timed(lambda: render(field, None, cam, bg, dense_cfg), device)
        rays = size * size
        q = psnr(fast["rgb"].cpu().numpy(), dense["rgb"].cpu().numpy())
        gain = dense["evaluated_per_ray"] / max(fast["evaluated_per_ray"], 1e-9)
        print(f"  {size:4d} px  occupancy+ERT: {rays / t_fast:10.0f} rays/s  {t_fast:6.2f} s  "
              f"samples/ray {fast['samples_per_ray']:6.2f}  evaluations/ray {fast['evaluated_per_ray']:6.2f}")
        print(f"  {size:4d} px  dense        : {rays / t_dense:10.0f} rays/s  {t_dense:6.2f} s  "
              f"samples/ray {dense['samples_per_ray']:6.2f}  (candidates in bbox {dense['candidates_per_ray']:.2f})")
        print(f"  {size:4d} px  gain {gain:.1f}x fewer field evaluations at PSNR(fast vs dense) = {q:.1f} dB; "
              f"occupancy alone keeps {fast['occupied_per_ray'] / dense['candidates_per_ray']:.1%} of candidates")
    for size in (64, 128):
        cam = gt_cameras(size, azimuths=(30,))[0]

        def step():
            out = render(field, occ, cam, bg, cfg.render, generator=torch.Generator().manual_seed(0))
            out["rgb"].mean().backward()
            return out

        step()
        times = [timed(step, device)[1] for _ in range(3)]
        print(f"  train render {size:3d} px (forward + backward, full image): {min(times):.3f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--batch-rays", type=int, default=4096)
    ap.add_argument("--gt-size", type=int, default=128)
    ap.add_argument("--export", default="", help="folder for a turntable mp4, a GLB and the checkpoint")
    args = ap.parse_args()
    torch.manual_seed(0)
    cfg = NerfConfig()
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, CUDA {torch.cuda.is_available()}")
    (cams, images, masks), t = timed(lambda: gt_views(args.gt_size), "cpu")
    print(f"GT: 4 views at {args.gt_size} px of the stand-in figure ({t:.1f} s)")
    field = AvatarField(cfg.field)
    field.init_from_mesh(*StandinField().mesh(96))
    occ = OccupancyGrid(cfg.occupancy, field=field)
    occ.fill_from_field(field, samples_per_cell=4, generator=torch.Generator().manual_seed(0))
    before = view_psnrs(field, occ, cams, images, masks, cfg=cfg)
    _, t = timed(lambda: fit_views(field, occ, cams, images, masks, cfg, steps=args.steps, batch_rays=args.batch_rays,
                                   progress=True), "cpu")
    after = view_psnrs(field, occ, cams, images, masks, cfg=cfg)
    print(f"fit (default nerf config, CPU): mean PSNR {sum(before) / 4:.2f} dB (mesh init) -> {sum(after) / 4:.2f} dB "
          f"after {args.steps} steps of {args.batch_rays} rays ({t:.1f} s, {t / args.steps:.3f} s/step); "
          f"per view {[round(p, 2) for p in after]}; occupied cells {occ.occupied_fraction():.1%}")
    if args.export:
        from pfavatar.nerf.checkpoint import save_field
        from pfavatar.nerf.export import extract_mesh, write_glb, write_turntable

        out = Path(args.export)
        save_field(out / "field.safetensors", field, occ)
        _, t = timed(lambda: write_turntable(out / "turntable.mp4", field, occ, replace(cfg.export, turntable_size=256),
                                             cfg.render), "cpu")
        (v, f, c), t2 = timed(lambda: extract_mesh(field, cfg.export.mesh_resolution, cfg.export.mesh_density_level), "cpu")
        write_glb(out / "avatar.glb", v, f, c)
        print(f"export: {out}/turntable.mp4 ({t:.1f} s), avatar.glb ({len(v)} vertices, {t2:.1f} s)")
    bench_device(field, occ, cfg, "cpu")
    if torch.cuda.is_available():
        bench_device(field, occ, cfg, "cuda")


if __name__ == "__main__":
    main()
