"""Demo avatar fidelity: the trained avatar vs the body-only initialisation vs the same run
without the album photometric term (and other ablations), on a synthetic subject's GT views.

Runs after `snakemake --cores 2 avatar/demo` (it reuses prep/, bodyfit/ and controlbooth/ of the
results folder and the subject's resolved config, profile included), trains each ablation
in-process with the same seed and prints one JSON line per variant. `oracle` trains on the
synthetic album's true poses, cameras and shape instead of the fitted ones.

    python benchmarks/boothavatar_ablation.py --subject demo --variants no_album
    python benchmarks/boothavatar_ablation.py --variants full no_sds oracle --size 256
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np


from pfavatar.avatar.album_term import AlbumTerm
from pfavatar.avatar.render import gt_views_folder, load_gt, protocol_cameras
from pfavatar.avatar.trainer import BoothAvatar, init_field, render_cameras
from pfavatar.body.config import body_model
from pfavatar.body.album_fit import AlbumFit
from pfavatar.synth.generator import ground_truth_fit
from pfavatar.config import deep_merge, from_dict
from pfavatar.workflow_config import load_yaml
from pfavatar.io.images import write_png
from pfavatar.evaluate.metrics import composite, evaluate_views
from pfavatar.nerf.occupancy import OccupancyGrid
from pfavatar import workflow_config

VARIANTS = {
    "full": {},
    "no_sds": {"weights": {"sds": 0.0}},
    "no_album": {"album": {"enabled": False}},
    "no_geo": {"geo": {"enabled": False}},
    "vanilla_sds": {"sds": {"skeleton": False}},
    "fixed_resolution": {"train": {"resolution": 64}},
    "opacity": {"album": {"opacity_weight": 0.05}},
    "oracle": {},  # the full method on a synthetic album's true poses, cameras and shape (bodyfit.source: ground_truth)
}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    root = Path(__file__).resolve().parents[1]
    ap.add_argument("--config", default=str(root / "config/config.yaml"))
    ap.add_argument("--overrides", default=None, help="a YAML merged over the config (e.g. profile changes)")
    ap.add_argument("--results", default=None, help="results folder (default: paths.results)")
    ap.add_argument("--subject", default="demo")
    ap.add_argument("--variants", nargs="+", default=["no_album"], help=f"body_init, {', '.join(VARIANTS)} or a name given by --define")
    ap.add_argument("--define", nargs="*", default=[], metavar="NAME=JSON",
                    help='extra variants as boothavatar overlays, e.g. \'opacity=\{"album": \{"opacity_weight": 0.1\}\}\'')
    ap.add_argument("--size", type=int, default=512, help="evaluation view size")
    ap.add_argument("--save", default=None, help="folder for one PNG per variant: its 4 views over the GT's")
    args = ap.parse_args()
    for d in args.define:
        name, _, overlay = d.partition("=")
        VARIANTS[name] = json.loads(overlay)
    config = load_yaml(args.config)
    if args.overrides:
        config = deep_merge(config, load_yaml(args.overrides))
    results = Path(args.results or root / workflow_config.PathsConfig(**(config.get("paths") or {})).results)
    model = body_model(workflow_config.stage_config(config, "body", args.subject))
    fitted = AlbumFit.from_json(json.loads((results / "bodyfit" / args.subject / "fit.json").read_text()), model)
    nerf = workflow_config.stage_config(config, "nerf", args.subject)
    base = workflow_config.stage_dict(config, "boothavatar", args.subject)
    album_dir = Path(str(workflow_config.subject_config(config, args.subject).album).replace("{results}", str(results)))
    gt_folder = gt_views_folder(album_dir if album_dir.is_absolute() else root / album_dir)
    if gt_folder is None:
        raise SystemExit(f"{album_dir}: no ../gt/views (not a synthetic album)")
    cams = protocol_cameras(fitted.body, args.size, gt_folder)
    gts = load_gt(gt_folder, args.size)
    samples = results / "prep" / args.subject / "samples.json"
    meta = json.loads(samples.read_text())
    for name in args.variants:
        t0 = time.time()
        fit = fitted
        if name == "oracle":
            ids = [p.id for p in fitted.photos]
            fit = AlbumFit.from_json(ground_truth_fit(gt_folder.parents[1], ids), model)
        body = fit.body
        if name == "body_init":
            field = init_field(nerf, body)
            occ = OccupancyGrid(nerf.occupancy, field=field)
            occ.update(field)
            steps = 0
        else:
            from pfavatar.avatar.trainer import BoothAvatarConfig

            cfg = from_dict(BoothAvatarConfig, deep_merge(base, VARIANTS[name]), prefix="boothavatar")
            album = AlbumTerm.build(samples, results, fit, cfg.album) if cfg.album.enabled else None
            guidance = None
            if cfg.weights.sds != 0.0:
                from pfavatar.diffusion.guidance import GuidanceModel

                backend = workflow_config.stage_config(config, "diffusion", args.subject)
                if backend.builtin_cache and not Path(backend.builtin_cache).is_absolute():
                    backend = from_dict(type(backend), {**workflow_config.stage_dict(config, "diffusion", args.subject),
                                                        "builtin_cache": str(results / backend.builtin_cache)}, "diffusion")
                guidance = GuidanceModel.load(backend, results / "controlbooth" / args.subject if cfg.personalized else None,
                                              pose_conditioning=cfg.sds.skeleton, root=root)
            tr = BoothAvatar(cfg, nerf, body, guidance=guidance, album=album, class_word=meta["class_word"], token=meta["token"])
            tr.train(Path(tempfile.mkdtemp()))
            field, occ, steps = tr.field, tr.occupancy, tr.step
        views = render_cameras(field, occ, cams, nerf)
        m = evaluate_views([(v["rgb"], v["alpha"]) for v in views], gts)["mean"]
        if args.save:
            Path(args.save).mkdir(parents=True, exist_ok=True)
            top = np.concatenate([v["composite"] for v in views], 1)
            bottom = np.concatenate([composite(g[0], g[1]) for g in gts], 1)
            write_png(Path(args.save) / f"{name}.png", np.concatenate([top, bottom], 0))
        print(json.dumps({"variant": name, "steps": steps, "seconds": round(time.time() - t0, 1), "size": args.size,
                          **{k: round(v, 4) for k, v in m.items()}}), flush=True)


if __name__ == "__main__":
    main()
