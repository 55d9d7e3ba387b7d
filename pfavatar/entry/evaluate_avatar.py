"""Rule `evaluate_avatar` (stage 2, the paper's Tables 2 and 3): the avatar's 4 GT-protocol
renders against the album (CLIP-I / DINO / CLIP-T, body and head) and, for a synthetic album,
against its GT views (PSNR / SSIM / LPIPS: PuzzleAvatar's protocol, full image, union of masks;
mask IoU) -> evaluate/avatar/<subject>/evaluation.json + manifest.json.

Head crops of the renders come from the avatar's canonical body keypoints projected with each
view's camera (views/cameras.json).
"""

import json
import time
from pathlib import Path


from pfavatar.avatar.render import GT_YAWS, gt_views_folder, load_gt
from pfavatar.avatar.saved import avatar_body
from pfavatar.body.camera import Camera
from pfavatar.body.config import BodyConfig
from pfavatar.body.skeleton import project_keypoints
from pfavatar.config import from_dict
from pfavatar.entry import common
from pfavatar.evaluate.album_refs import album_items
from pfavatar.evaluate.identity import identity_scores
from pfavatar.evaluate.metrics import evaluate_views
from pfavatar.evaluate.models import EvaluateConfig, load_networks
from pfavatar.io.images import read_image
from pfavatar.io.atomic import atomic_dir, write_json

VIEW_OF_YAW = {0: "front view", 90: "side view", 180: "back view", 270: "side view"}


def main(argv=None):
    p = common.parser(__doc__, threads=0)
    p.add_argument("--body", default="{}", help="resolved `body` config as JSON")
    p.add_argument("--avatar", required=True, help="avatar/<subject>")
    p.add_argument("--samples", required=True, help="prep/<subject>/samples.json")
    p.add_argument("--album", required=True, help="the album folder (a synthetic album has ../gt/views)")
    p.add_argument("--data-root", default=".", help="folder the samples.json paths are relative to (results/)")
    p.add_argument("--out", required=True)
    common.add_device(p)
    args = p.parse_args(argv)
    common.start(args)
    started = time.time()
    cfg = common.parse_params(EvaluateConfig, args.params, "evaluate")
    body = avatar_body(Path(args.avatar) / "avatar.json", from_dict(BodyConfig, json.loads(args.body), prefix="body"))
    views = Path(args.avatar) / "views"
    cams = json.loads((views / "cameras.json").read_text())
    renders = []
    for yaw in GT_YAWS:
        over_white, alpha = read_image(views / f"rgb_{yaw:03d}.png"), read_image(views / f"mask_{yaw:03d}.png", "gray")
        renders.append((over_white - (1 - alpha[..., None]), alpha))  # back to premultiplied
    networks = load_networks(cfg, device=common.device(args.device))
    meta = json.loads(Path(args.samples).read_text())
    items = [{"image": read_image(views / f"rgb_{yaw:03d}.png"),
              "keypoints": project_keypoints(body, Camera.from_json(cams[f"{yaw:03d}"])).body,
              "prompt": cfg.prompt.format(class_word=meta["class_word"], view=VIEW_OF_YAW[yaw]),
              "head_prompt": cfg.head_prompt.format(class_word=meta["class_word"])} for yaw in GT_YAWS]
    evaluation = {"unavailable": networks.unavailable,
                  "identity": identity_scores(networks, items, album_items(Path(args.samples), Path(args.data_root)), cfg)}
    gt_folder = gt_views_folder(Path(args.album))
    if gt_folder is not None:
        size = renders[0][0].shape[0]
        evaluation["image"] = evaluate_views(renders, load_gt(gt_folder, size), networks.lpips)
        evaluation["gt"] = str(gt_folder)
    with atomic_dir(args.out) as tmp:
        write_json(tmp / "evaluation.json", evaluation)
        write_json(tmp / "manifest.json", common.manifest("evaluate_avatar", cfg, None, started))
    common.log.info("stage-2: identity %s; image %s", evaluation["identity"],
                    evaluation.get("image", {}).get("puzzle"))


if __name__ == "__main__":
    common.run(main)
