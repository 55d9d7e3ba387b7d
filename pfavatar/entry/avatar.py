"""Rule `avatar`: the finished avatar -> avatar/<subject>/ (its config section: `render`, what is rendered and exported).

avatar.safetensors + avatar.json (the canonical NeRF), views/rgb_{000,090,180,270}.png and
mask_*.png (512 px, GT protocol; gt_*.png the synthetic album's GT views), turntable.mp4,
avatar.glb, the take-away exports with a baked texture (avatar_rigged.glb skinned to the body's
skeleton with the walk cycle, avatar.vrm, avatar.obj + .mtl + avatar_texture.png; exports.json),
evaluation.json (PSNR/SSIM/mask IoU against the GT views of a synthetic album, and of the
body-only initialisation; `holdout`: the album photos BoothAvatar held out, predicted by the
avatar and by the untextured body, any album), contact_sheet.png (the album), summary.png,
manifest.json, and index.html (the offline page: viewer.js + models.js beside it).
"""

import json
import shutil
import time
from pathlib import Path

import numpy as np
import torch

from pfavatar.avatar.render import (
    GT_YAWS, RenderOutputsConfig, gt_views_folder, load_gt, protocol_cameras, score_views, summary_page, write_avatar_files,
)
from pfavatar.avatar.saved import Avatar, load_avatar
from pfavatar.avatar.trainer import init_field, render_cameras
from pfavatar.body.config import BodyConfig, build_body
from pfavatar.body.coverage import coverage_lines
from pfavatar.body.stature import stature_line
from pfavatar.config import from_dict
from pfavatar.entry import common
from pfavatar.evaluate.fit_accuracy import fit_accuracy, refined_fit
from pfavatar.evaluate.holdout import holdout_scores, load_holdout_inputs
from pfavatar.evaluate.models import EvaluateConfig, load_networks
from pfavatar.io.atomic import atomic_dir, write_json
from pfavatar.io.images import read_image, write_png
from pfavatar.nerf.config import NerfConfig
from pfavatar.nerf.field import PRIOR_BUFFERS, AvatarField
from pfavatar.nerf.hashgrid import UntrainedGrid
from pfavatar.nerf.occupancy import OccupancyGrid
from pfavatar.page.bundle import write_models, write_viewer
from pfavatar.page.html import avatar_page


def untextured(nerf_cfg: NerfConfig, body, occupancy_cfg, device: torch.device, seed: int,
               prior_of: AvatarField | None = None) -> tuple:
    """The body-only initialisation of `body` and its occupancy grid (the untextured baseline):
    drawn from BoothAvatar's `seed`, so its colour is that of the field BoothAvatar started from,
    whatever ran before; its untrained hash grid's lookups are skipped (the same images to 1e-4,
    much faster). `prior_of`: a field initialised from the same body, whose mesh prior is copied
    (the body's signed distance is the slow part of an initialisation)."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        if prior_of is None:
            field = init_field(nerf_cfg, body, device)
        else:
            field = AvatarField(nerf_cfg.field).to(device)
            field.load_state_dict({k: prior_of.state_dict()[k] for k in PRIOR_BUFFERS}, strict=False)
        field.encoding = UntrainedGrid(field.encoding.output_dim).to(device)
        occupancy = OccupancyGrid(occupancy_cfg, field=field).to(device)
        occupancy.update(field)
    return field, occupancy


def parse_args(argv=None):
    p = common.parser(__doc__, threads=0)
    p.add_argument("--nerf", required=True, help="resolved `nerf` config as JSON")
    p.add_argument("--body", required=True, help="resolved `body` config as JSON")
    p.add_argument("--avatar", required=True, help="boothavatar/<subject>")
    p.add_argument("--prep", required=True, help="prep/<subject>")
    p.add_argument("--bodyfit", required=True, help="bodyfit/<subject> (its coverage.json goes in the summary)")
    p.add_argument("--controlbooth", default="", help="controlbooth/<subject> (its samples.png goes in the summary)")
    p.add_argument("--album", required=True, help="the album folder (a synthetic album has ../gt/views)")
    p.add_argument("--evaluate", default="{}", help="resolved `evaluate` config as JSON (its LPIPS network scores the held-out photos)")
    p.add_argument("--out", required=True)
    common.add_device(p)
    return p.parse_args(argv)


def evaluate(tmp: Path, views: list[dict], cams, avatar: Avatar, inits: dict, gt_folder: Path | None, held_out: list,
             cfg: RenderOutputsConfig, nerf_cfg: NerfConfig, args) -> tuple[dict, list | None]:
    """(evaluation.json's content, the GT views): the refined fit's accuracy on a synthetic album,
    the views and untextured bodies against the GT views, and the held-out photos."""
    evaluation, gts = {}, None
    src, synthetic = Path(args.avatar), Path(args.album).parent
    refined = [r for r in json.loads((src / "photo_params.json").read_text()) if "w2c" in r or "pose" in r]
    if cfg.evaluate and refined and (synthetic / "gt" / "photos.json").is_file():  # the fit once BoothAvatar refined its cameras and poses
        fit = json.loads((Path(args.bodyfit) / "fit.json").read_text())
        evaluation["fit_refined"] = fit_accuracy(refined_fit(fit, refined), synthetic)
    if gt_folder is not None:
        gts = load_gt(gt_folder, cfg.view_size)
        for yaw, (rgb, _) in zip(GT_YAWS, gts):
            write_png(tmp / "views" / f"gt_{yaw:03d}.png", rgb)
        evaluation["avatar"] = score_views(views, gts)
        for key, (init, init_occ) in inits.items():
            with torch.no_grad():
                iv = render_cameras(init, init_occ, cams, nerf_cfg)
            evaluation[key] = score_views(iv, gts)
        evaluation["gt"] = str(gt_folder)
    if held_out:
        networks = load_networks(from_dict(EvaluateConfig, json.loads(args.evaluate), prefix="evaluate"), families=("lpips",))
        evaluation["holdout"] = {"avatar": holdout_scores(avatar, held_out, nerf_cfg.render, networks.lpips)}
        if "body_init" in inits:
            evaluation["holdout"]["body_init"] = holdout_scores(Avatar(*inits["body_init"], avatar.body), held_out,
                                                                nerf_cfg.render, networks.lpips)
        evaluation["holdout"]["unavailable"] = networks.unavailable
    return evaluation, gts


def summary_lines(samples: dict, src: Path, evaluation: dict, coverage: dict, stature: dict) -> list[str]:
    """The summary's text: steps, the body's stature and its source, album photos used, coverage, the scores."""
    lines = [f"subject {samples['subject']}  steps {json.loads((src / 'manifest.json').read_text()).get('steps')}",
             stature_line(stature, samples['subject'])]
    report = json.loads((src / "album_report.json").read_text())
    if report:
        used = [r for r in report if r.get("used")]
        lines.append(f"album photos used by the photometric term: {len(used)}/{len(report)}; mean share of the mask "
                     f"reached by the fitted body {np.mean([r['mask_coverage'] for r in used]) if used else float('nan'):.2f}")
    lines += coverage_lines(coverage)
    for k, v in evaluation.get("holdout", {}).items():
        if k != "unavailable":
            m = v["mean"]
            lines.append(f"held-out photos, {k}: PSNR in the person mask {m['psnr']:.2f} dB  SSIM {m['ssim']:.3f}  "
                         f"(render on {100 * m['coverage']:.0f} % of it: {m['psnr_covered']:.2f} dB; "
                         f"{100 * m['unseen']:.0f} % unseen by trained photos: {m['psnr_unseen']:.2f} dB)")
            lines.append(f"held-out photos, {k}, over the photo: PSNR {m['psnr_union']:.2f} dB, "
                         f"{m['psnr_union_matched']:.2f} dB under the photo's own light and white balance")
    for k in ("avatar", "body_init", "configured_body_init"):
        if k in evaluation:
            m = evaluation[k]["mean"]
            lines.append(f"{k}: PSNR {m['psnr']:.2f} dB  PSNR in union of masks {m['psnr_union']:.2f} dB  "
                         f"SSIM {m['ssim']:.3f}  mask IoU {m['mask_iou']:.3f}")
    return lines


def write_page(tmp: Path, prep: Path, subject: str, gt: bool, evaluation: dict, coverage: dict, lines: list[str]) -> None:
    """index.html, the offline page (with the rigged avatar's viewer when the exports were written)."""
    sheet = prep / "contact_sheet.png"
    if sheet.is_file():
        shutil.copy2(sheet, tmp / "contact_sheet.png")
    exports = json.loads((tmp / "exports.json").read_text()) if (tmp / "exports.json").is_file() else None
    if exports:
        write_viewer(tmp / "viewer.js")
        write_models(tmp / "models.js", glb=tmp / "avatar_rigged.glb", vrm=tmp / "avatar.vrm")
    avatar_page(tmp, subject, yaws=GT_YAWS, gt=gt, evaluation=evaluation, coverage=coverage_lines(coverage),
                exports=exports, notes=lines[:3])


def main(argv=None):
    args = parse_args(argv)
    common.start(args)
    cfg = common.parse_params(RenderOutputsConfig, args.params, "render")
    nerf_cfg = from_dict(NerfConfig, json.loads(args.nerf), prefix="nerf")
    started = time.time()
    src, prep = Path(args.avatar), Path(args.prep)
    body_cfg = from_dict(BodyConfig, json.loads(args.body), prefix="body")
    device = common.device(args.device)
    avatar = load_avatar(src, body_cfg, device)
    gt_folder = gt_views_folder(Path(args.album)) if cfg.evaluate else None
    cams = protocol_cameras(avatar.body, cfg.view_size, gt_folder)
    samples = json.loads((prep / "samples.json").read_text())
    held_out = load_holdout_inputs(src, Path(args.bodyfit), prep, avatar.body, cfg.holdout_size) if cfg.evaluate else []
    inits = {}  # the untextured starting bodies: the fitted one (GT views and held-out photos) and the configured one (GT views)
    seed = int(json.loads((src / "manifest.json").read_text()).get("seed") or 0)  # BoothAvatar's
    if cfg.evaluate_body_init and (gt_folder is not None or held_out):
        inits["body_init"] = untextured(nerf_cfg, avatar.body, avatar.occupancy.cfg, device, seed, prior_of=avatar.field)
    if cfg.evaluate_body_init and gt_folder is not None:
        inits["configured_body_init"] = untextured(nerf_cfg, build_body(body_cfg), avatar.occupancy.cfg, device, seed)
    with atomic_dir(args.out) as tmp:
        for name in ("avatar.safetensors", "avatar.json", "loss_curves.png", "album_report.json", "photo_params.json", "loss_log.json", "loss_log.csv"):
            shutil.copy2(src / name, tmp / name)
        views = write_avatar_files(tmp, avatar.field, avatar.occupancy, cams, cfg, nerf_cfg, avatar.body, samples["subject"])
        evaluation, gts = evaluate(tmp, views, cams, avatar, inits, gt_folder, held_out, cfg, nerf_cfg, args)
        if evaluation:
            write_json(tmp / "evaluation.json", evaluation)
            common.log.info("evaluation: %s", {k: v["mean"] for k, v in evaluation.items() if isinstance(v, dict) and "mean" in v})
            if "holdout" in evaluation:
                common.log.info("held-out photos: %s", {k: v["mean"] for k, v in evaluation["holdout"].items() if k != "unavailable"})
        coverage = json.loads((Path(args.bodyfit) / "coverage.json").read_text())
        write_json(tmp / "coverage.json", coverage)
        stature = json.loads((Path(args.bodyfit) / "fit.json").read_text()).get("stature") or {}
        lines = summary_lines(samples, src, evaluation, coverage, stature)
        album = [read_image(prep.parent.parent / s["image"]) for s in samples["samples"] if s.get("kind") == "photo"][:8]
        grid = Path(args.controlbooth) / "samples.png" if args.controlbooth else None
        summary_page(tmp / "summary.png", album, read_image(grid) if grid is not None and grid.is_file() else None,
                     [v["composite"] for v in views], [g[0] for g in gts] if gts is not None else None,
                     read_image(src / "loss_curves.png"), lines)
        write_json(tmp / "manifest.json", common.manifest("avatar", cfg, None, started, nerf=json.loads(args.nerf),
                                                          evaluation=evaluation["avatar"]["mean"] if "avatar" in evaluation else None))
        if cfg.page:
            write_page(tmp, prep, samples["subject"], gt_folder is not None, evaluation, coverage, lines)


if __name__ == "__main__":
    common.run(main)
