"""Rule `tryon`: a text-guided edit of a finished avatar -> tryon/<subject>/<edit>/.

Continues distilling boothavatar/<subject>'s NeRF with the edit's prompt inside the edit's outfit
region (`pfavatar.avatar.tryon`). Writes what avatar/<subject> holds (avatar.safetensors + .json,
views/rgb_*.png + mask_*.png + cameras.json, turntable.mp4, avatar.glb, loss_log.json + .csv,
loss_curves.png, summary.png) plus views/region_*.png (the region's projection) and tryon.json
(mean absolute change of the views inside and outside the region, against the original avatar's
renders from the same cameras), manifest.json. Resumable state lives in --work.
"""

import hashlib
import json
import time
from pathlib import Path

import numpy as np

from pfavatar.avatar.render import (
    RenderOutputsConfig, gt_views_folder, page, protocol_cameras, write_avatar_files,
)
from pfavatar.avatar.saved import load_avatar
from pfavatar.avatar.trainer import BoothAvatarConfig, load_guidance, render_cameras
from pfavatar.avatar.tryon import TryOn, TryOnConfig, edit_run_config, region_change, region_projection
from pfavatar.body.config import BodyConfig
from pfavatar.config import config_hash, from_dict, to_dict
from pfavatar.entry import common
from pfavatar.errors import ConfigError
from pfavatar.io.atomic import atomic_dir, write_json
from pfavatar.io.images import read_image, write_png
from pfavatar.io.loss_log import write_loss_log
from pfavatar.nerf.checkpoint import save_field
from pfavatar.nerf.config import NerfConfig


def parse_args(argv=None):
    p = common.parser(__doc__, threads=0)
    p.add_argument("--edit", required=True, help="the edit's name under tryon.edits")
    p.add_argument("--boothavatar", required=True, help="resolved `boothavatar` config as JSON (SDS, cameras, L_geo)")
    p.add_argument("--nerf", required=True, help="resolved `nerf` config as JSON")
    p.add_argument("--body", required=True, help="resolved `body` config as JSON")
    p.add_argument("--backend", required=True, help="resolved `diffusion` config as JSON")
    p.add_argument("--render", required=True, help="resolved `render` config as JSON (views, turntable, mesh)")
    p.add_argument("--avatar", required=True, help="boothavatar/<subject> (the avatar to edit)")
    p.add_argument("--prep", required=True, help="prep/<subject> (token and class word)")
    p.add_argument("--controlbooth", required=True, help="controlbooth/<subject> (personalized weights)")
    p.add_argument("--album", required=True, help="the album folder (a synthetic album's GT cameras give the views)")
    p.add_argument("--work", required=True, help="resumable state folder, kept across runs")
    p.add_argument("--out", required=True)
    return p.parse_args(argv)


def write_region_outputs(tmp: Path, trainer: TryOn, original: list[dict], views: list[dict], cams, args, edit) -> dict:
    """views/region_*.png (where the region projects, before or after) and tryon.json; returns the
    views' change inside and outside the region."""
    masks = [region_projection(o, c, trainer.region) | region_projection(e, c, trainer.region)
             for o, e, c in zip(original, views, cams)]
    for yaw, m in zip((0, 90, 180, 270), masks):
        write_png(tmp / "views" / f"region_{yaw:03d}.png", m.astype(np.float32))
    change = region_change([v["composite"] for v in original], [v["composite"] for v in views], masks)
    common.log.info("change of the views: %.4f inside the region, %.4f outside", change["inside_mean_abs"],
                    change["outside_mean_abs"])
    write_json(tmp / "tryon.json", {"edit": args.edit, "prompt": edit.prompt, "region": edit.region,
                                    "sds_prompt": trainer.prompt_for("front", "body"), "change": change})
    return {"change": change, "masks": masks}


def main(argv=None):
    args = parse_args(argv)
    common.start(args)
    started = time.time()
    cfg = common.parse_params(TryOnConfig, args.params, "tryon")
    if args.edit not in cfg.edits:
        raise ConfigError(f"tryon.edits: no edit {args.edit!r} (known: {', '.join(sorted(cfg.edits)) or 'none'})")
    edit = cfg.edits[args.edit]
    booth = from_dict(BoothAvatarConfig, json.loads(args.boothavatar), prefix="boothavatar")
    nerf_cfg = from_dict(NerfConfig, json.loads(args.nerf), prefix="nerf")
    render_cfg = from_dict(RenderOutputsConfig, json.loads(args.render), prefix="render")
    body_cfg = from_dict(BodyConfig, json.loads(args.body), prefix="body")
    src = Path(args.avatar)
    device = common.backend_device(args.backend)
    avatar = load_avatar(src, body_cfg, device)
    field, occupancy, body = avatar.field, avatar.occupancy, avatar.body
    meta = json.loads((Path(args.prep) / "samples.json").read_text())
    guidance = load_guidance(edit_run_config(booth, cfg, edit), json.loads(args.backend), args.controlbooth)
    trainer = TryOn(cfg, edit, booth, nerf_cfg, body, start=(field, occupancy), guidance=guidance,
                    class_word=meta["class_word"], token=meta["token"], device=device)
    cams = protocol_cameras(body, render_cfg.view_size, gt_views_folder(Path(args.album)) if render_cfg.evaluate else None)
    original = render_cameras(field, occupancy, cams, nerf_cfg)
    before = [v["composite"] for v in original]
    common.log.info("edit %s: %r on %s (%.1f%% of the region grid)", args.edit, edit.prompt, edit.region,
                    100 * trainer.region.occupied_fraction())

    source_hash = hashlib.sha256((src / "avatar.safetensors").read_bytes()).hexdigest()
    fingerprint = config_hash({"tryon": to_dict(cfg), "boothavatar": to_dict(booth), "nerf": json.loads(args.nerf),
                               "body": json.loads(args.body), "avatar": source_hash, "samples": meta})
    history = trainer.train(Path(args.work), fingerprint=fingerprint)
    with atomic_dir(args.out) as tmp:
        save_field(tmp / "avatar.safetensors", trainer.field, trainer.occupancy,
                   extra={"subject": meta["subject"], "edit": args.edit, "prompt": edit.prompt, "region": edit.region,
                          "steps": trainer.step, "body": body.to_json()})
        views = write_avatar_files(tmp, trainer.field, trainer.occupancy, cams, render_cfg, nerf_cfg, body,
                                   f"{meta['subject']} ({args.edit})")
        region = write_region_outputs(tmp, trainer, original, views, cams, args, edit)
        change, masks, after = region["change"], region["masks"], [v["composite"] for v in views]
        write_loss_log(history, tmp, "tryon")
        page(tmp / "summary.png", [
            ("original avatar: views 0/90/180/270", before, 300),
            (f"try-on {args.edit}: {edit.prompt} ({edit.region})", after, 300),
            ("region projection", [np.repeat(m[..., None], 3, axis=-1).astype(np.float32) for m in masks], 150),
            ("loss curves", [read_image(tmp / "loss_curves.png")], 260),
        ], [f"subject {meta['subject']}  edit {args.edit}  steps {trainer.step}  SDS prompt: {trainer.prompt_for('front', 'body')}",
            f"mean abs change of the views: inside the region {change['inside_mean_abs']:.4f}, "
            f"outside {change['outside_mean_abs']:.4f} (99th percentile {change['outside_p99_abs']:.4f})"])
        write_json(tmp / "manifest.json", common.manifest(
            "tryon", cfg, cfg.train.seed, started, edit=args.edit, boothavatar=to_dict(booth), nerf=json.loads(args.nerf),
            body=json.loads(args.body), source=str(src), source_sha256=source_hash, steps=trainer.step,
            skipped_steps=trainer.skipped, sds=guidance is not None, change=change))


if __name__ == "__main__":
    common.run(main)
