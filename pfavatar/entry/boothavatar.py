"""Rule `boothavatar`: distil the canonical avatar -> boothavatar/<subject>/.

Writes avatar.safetensors + avatar.json (the NeRF and its occupancy grid, loadable with
`pfavatar.nerf.checkpoint.load_field`), loss_log.json + .csv (loss per term per step),
loss_curves.png, album_report.json (per photo: used, held out, or why not), photo_params.json
(per trained photo: its learned colour transform and, with `album.refine`, its refined camera
and the change), validation/ (periodic renders) and manifest.json. Resumable state lives in --work (kept across a killed run).
"""

import json
import time
from pathlib import Path

import numpy as np

from pfavatar.avatar.album_term import AlbumTerm
from pfavatar.avatar.trainer import BoothAvatar, BoothAvatarConfig, load_guidance, render_cameras
from pfavatar.body.camera import Camera
from pfavatar.body.config import BodyConfig, body_model
from pfavatar.body.album_fit import AlbumFit
from pfavatar.config import config_hash, from_dict, to_dict
from pfavatar.entry import common
from pfavatar.io.atomic import atomic_dir, write_json
from pfavatar.io.images import write_png
from pfavatar.io.loss_log import write_loss_log
from pfavatar.nerf.checkpoint import save_field
from pfavatar.nerf.config import NerfConfig




def validation_cameras(body, size: int) -> list[Camera]:
    top = float(body.vertices[:, 1].max())
    return [Camera.orbit(az, 5.0, 3.0, 40.0, size, size, target=(0.0, 0.5 * top, 0.0)) for az in (0, 90, 180, 270)]


def main(argv=None):
    p = common.parser(__doc__, threads=0)
    p.add_argument("--nerf", required=True, help="resolved `nerf` config as JSON")
    p.add_argument("--body", required=True, help="resolved `body` config as JSON")
    p.add_argument("--backend", required=True, help="resolved `diffusion` config as JSON")
    p.add_argument("--samples", required=True, help="prep/<subject>/samples.json")
    p.add_argument("--fit", required=True, help="bodyfit/<subject>/fit.json (the body shape and photo fits)")
    p.add_argument("--controlbooth", required=True, help="controlbooth/<subject> (personalized weights)")
    p.add_argument("--data-root", default=".", help="folder the samples.json paths are relative to (results/)")
    p.add_argument("--work", required=True, help="resumable state folder, kept across runs")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    common.start(args)
    cfg = common.parse_params(BoothAvatarConfig, args.params, "boothavatar")
    nerf_cfg = from_dict(NerfConfig, json.loads(args.nerf), prefix="nerf")
    body_cfg = from_dict(BodyConfig, json.loads(args.body), prefix="body")
    started = time.time()
    meta = json.loads(Path(args.samples).read_text())
    fit = AlbumFit.from_json(json.loads(Path(args.fit).read_text()), body_model(body_cfg))
    body = fit.body  # the avatar lives in the canonical space of the album's fitted body

    album = None
    if cfg.album.enabled:
        album = AlbumTerm.build(Path(args.samples), Path(args.data_root), fit, cfg.album)
        common.log.info("album term: %d of %d photos usable, %d person pixels, %.1f MB", len(album.entries),
                        len(album.report), len(album), album.nbytes() / 1e6)
    guidance = load_guidance(cfg, json.loads(args.backend), args.controlbooth)
    trainer = BoothAvatar(cfg, nerf_cfg, body, guidance=guidance, album=album, class_word=meta["class_word"], token=meta["token"],
                          device=common.backend_device(args.backend))
    val_dir = Path(args.work) / "validation"
    cams = validation_cameras(body, cfg.train.validation_size)

    def validate(step: int) -> None:
        views = render_cameras(trainer.field, trainer.occupancy, cams, nerf_cfg)
        write_png(val_dir / f"step_{step:06d}.png", np.concatenate([v["composite"] for v in views], axis=1))

    fingerprint = config_hash({"boothavatar": to_dict(cfg), "nerf": json.loads(args.nerf), "body": json.loads(args.body),
                               "fit": fit.to_json(), "samples": meta})
    history = trainer.train(Path(args.work), validate=validate, fingerprint=fingerprint)
    with atomic_dir(args.out) as tmp:
        save_field(tmp / "avatar.safetensors", trainer.field, trainer.occupancy,
                   extra={"subject": meta["subject"], "steps": trainer.step, "body": body.to_json()})
        write_loss_log(history, tmp, "boothavatar")
        write_json(tmp / "album_report.json", album.report if album is not None else [])
        write_json(tmp / "photo_params.json", album.photo_params() if album is not None else [])
        if val_dir.is_dir():
            (tmp / "validation").mkdir()
            for f in sorted(val_dir.glob("*.png")):
                (tmp / "validation" / f.name).write_bytes(f.read_bytes())
        write_json(tmp / "manifest.json", common.manifest(
            "boothavatar", cfg, cfg.train.seed, started, nerf=json.loads(args.nerf), body=json.loads(args.body),
            steps=trainer.step, skipped_steps=trainer.skipped, sds=guidance is not None,
            album_photos_used=len(album.entries) if album is not None else 0, fit_source=fit.source,
            final={k: v for k, v in history[-1].items() if isinstance(v, float)} if history else {},
        ))
    common.clear_work(args.work)


if __name__ == "__main__":
    common.run(main)
