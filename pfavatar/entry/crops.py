"""Rule `crops`: head crops with their own masks and pose maps -> crops/<subject>/."""

import json
import time
from pathlib import Path

import cv2
import numpy as np

from pfavatar.entry import common
from pfavatar.io.atomic import atomic_dir, write_json
from pfavatar.io.images import read_png, write_png
from pfavatar.pose.openpose import draw_skeleton
from pfavatar.preprocess.crops import CropsConfig, crop_keypoints, crop_square, head_box
from pfavatar.preprocess.pose import record_arrays
from pfavatar.preprocess.report import read_report, write_report


def main(argv=None):
    p = common.parser(__doc__)
    for name in ("ingest", "segment", "pose", "out"):
        p.add_argument(f"--{name}", required=True)
    args = p.parse_args(argv)
    common.start(args)
    cfg = common.parse_params(CropsConfig, args.params, "crops")
    started = time.time()
    ingest, seg, pose = Path(args.ingest), Path(args.segment), Path(args.pose)
    crops, skipped = [], {}
    with atomic_dir(args.out) as tmp:
        for iid in read_report(pose)["kept"] if cfg.enabled else []:
            record = json.loads((pose / "keypoints" / f"{iid}.json").read_text())
            body, hands = record_arrays(record)
            box = head_box(body, record["width"], record["height"], cfg)
            if box is None:
                skipped[iid] = "no visible face of usable size"
                continue
            x0, y0, side = box
            cid = f"{iid}_head"
            rgb = read_png(ingest / "images" / f"{iid}.png")
            mask = read_png(seg / "masks" / f"{iid}.png", "gray")
            crop_rgb = crop_square(rgb, x0, y0, side, cfg.size)
            crop_mask = crop_square(mask, x0, y0, side, cfg.size, cv2.INTER_NEAREST)
            cbody = crop_keypoints(body, x0, y0, side, cfg.size)
            chands = tuple(crop_keypoints(h, x0, y0, side, cfg.size) for h in hands)
            write_png(tmp / "images" / f"{cid}.png", crop_rgb)
            write_png(tmp / "masks" / f"{cid}.png", crop_mask)
            a = (crop_mask > 127).astype(np.float32)
            write_png(tmp / "rgba" / f"{cid}.png", np.dstack([crop_rgb / 255.0 * a[..., None], a]))
            write_png(tmp / "maps" / f"{cid}.png", draw_skeleton(cbody, cfg.size, cfg.size, hands=chands))
            write_json(tmp / "keypoints" / f"{cid}.json", {
                "width": cfg.size, "height": cfg.size, "body": cbody.round(3).tolist(),
                "hands": {s: None if h is None else h.round(3).tolist() for s, h in zip(("left", "right"), chands)},
                "blazepose": None, "world_landmarks": None,
                "crop_of": iid, "box": {"x0": x0, "y0": y0, "side": side},
            })
            crops.append({"id": cid, "source": iid})
        write_report(tmp, {"stage": "crops", "enabled": cfg.enabled, "crops": crops, "skipped": skipped})
        write_json(tmp / "manifest.json", common.manifest("crops", cfg, None, started))


if __name__ == "__main__":
    common.run(main)
