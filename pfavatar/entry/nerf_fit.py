"""Tool: fit the avatar NeRF to a synthetic album's 4 GT views (data/synth/<name>/gt/views) -> a
checkpoint, turntable mp4, GLB mesh, the 4 re-rendered views and their PSNR (the NeRF's end-to-end
check on a real body; `--params` is the `nerf` config section as JSON).

    python -m pfavatar.entry.nerf_fit --album data/synth/demo --out results/nerf_fit/demo --steps 300
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch

from pfavatar.body.camera import Camera
from pfavatar.entry import common
from pfavatar.errors import InputError
from pfavatar.io.atomic import atomic_dir, write_json
from pfavatar.io.images import read_png, write_png
from pfavatar.nerf.checkpoint import save_field
from pfavatar.nerf.config import NerfConfig
from pfavatar.nerf.export import extract_mesh, render_views, write_glb, write_turntable
from pfavatar.nerf.field import AvatarField
from pfavatar.nerf.fit import fit_views, view_psnrs
from pfavatar.nerf.occupancy import OccupancyGrid


def load_gt_views(album: Path, size: int):
    """The GT views' cameras (resized to `size`), images (V, H, W, 3) and masks (V, H, W)."""
    views = album / "gt" / "views"
    meta_path = views / "cameras.json"
    if not meta_path.is_file():
        raise InputError(f"{meta_path}: GT views not found (run the synth rule for this album first)")
    cams, imgs, masks = [], [], []
    for key, cam_json in sorted(json.loads(meta_path.read_text())["cameras"].items()):
        cam = Camera.from_json(cam_json)
        rgb = read_png(views / f"rgb_{key}.png", "rgb")
        mask = read_png(views / f"mask_{key}.png", "gray")
        t = torch.tensor(np.concatenate([rgb, mask[..., None]], -1), dtype=torch.float32).permute(2, 0, 1)[None] / 255
        t = torch.nn.functional.interpolate(t, size=(size, size), mode="area")[0].permute(1, 2, 0)
        cams.append(cam.resized(size, size))
        imgs.append(t[..., :3])
        masks.append(t[..., 3])
    imgs, masks = torch.stack(imgs), torch.stack(masks)
    # the GT PNGs are composited over white: recover the foreground colour where partly covered
    imgs = ((imgs - (1 - masks[..., None])) / masks[..., None].clamp(min=1e-3)).clamp(0, 1)
    return cams, imgs, masks


def main(argv=None):
    p = common.parser(__doc__.splitlines()[0])
    p.add_argument("--album", required=True, help="a synthetic album folder (with gt/)")
    p.add_argument("--out", required=True)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--size", type=int, default=128, help="GT views are downsampled to this size for fitting")
    p.add_argument("--batch-rays", type=int, default=4096)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    common.setup_logging(args.log)
    cfg = common.parse_params(NerfConfig, args.params, "nerf")
    started = time.time()
    from pfavatar.synth.album import load_body

    album = Path(args.album)
    cams, images, masks = load_gt_views(album, args.size)
    body = load_body(album)
    torch.manual_seed(args.seed)
    field = AvatarField(cfg.field)
    field.init_from_mesh(body.vertices.numpy(), body.faces.numpy())
    occ = OccupancyGrid(cfg.occupancy, field=field)
    occ.fill_from_field(field, samples_per_cell=4, generator=torch.Generator().manual_seed(args.seed))
    before = view_psnrs(field, occ, cams, images, masks, cfg=cfg)
    fit_views(field, occ, cams, images, masks, cfg, steps=args.steps, batch_rays=args.batch_rays, seed=args.seed,
              progress=True)
    after = view_psnrs(field, occ, cams, images, masks, cfg=cfg)
    common.log.info("PSNR on the %d GT views: %.2f dB (body init) -> %.2f dB after %d steps", len(cams),
                    np.mean(before), np.mean(after), args.steps)
    with atomic_dir(args.out) as tmp:
        tmp = Path(tmp)
        save_field(tmp / "field.safetensors", field, occ)
        views = render_views(field, occ, cams, cfg.render.export_background, cfg.render)
        write_png(tmp / "views.png", np.concatenate([v["rgb"] for v in views], axis=1))
        write_turntable(tmp / "turntable.mp4", field, occ, cfg.export, cfg.render, cfg.render.export_background)
        write_glb(tmp / "avatar.glb", *extract_mesh(field, cfg.export.mesh_resolution, cfg.export.mesh_density_level))
        metrics = {"psnr_body_init": before, "psnr": after, "steps": args.steps, "size": args.size}
        write_json(tmp / "metrics.json", metrics)
        write_json(tmp / "manifest.json", common.manifest("nerf_fit", cfg, args.seed, started, **metrics))


if __name__ == "__main__":
    common.run(main)
