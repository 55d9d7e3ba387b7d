"""Rule `pose`: ingest + segment -> pose/<subject>/ (OpenPose-18 keypoints JSON, skeleton maps)."""

import time
from pathlib import Path

import numpy as np

from pfavatar.entry import common
from pfavatar.io.atomic import atomic_dir, write_json
from pfavatar.io.images import read_png, write_png
from pfavatar.preprocess.pose import PoseConfig, estimate_pose, pose_map
from pfavatar.preprocess.report import process_each, read_report, require_min_images, stage_report, write_report
from pfavatar.preprocess.segment import Rejected


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--ingest", required=True)
    p.add_argument("--segment", required=True)
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    common.start(args)
    cfg = common.parse_params(PoseConfig, args.params, "pose")
    started = time.time()
    ingest, seg = Path(args.ingest), Path(args.segment)
    prev = read_report(seg)
    with atomic_dir(args.out) as tmp:

        def process(iid: str) -> None:
            rgb = read_png(ingest / "images" / f"{iid}.png")
            if cfg.masked_input:
                mask = read_png(seg / "masks" / f"{iid}.png", "gray") > 127
                rgb = (rgb * mask[..., None]).astype(np.uint8)
            record = estimate_pose(rgb, cfg)
            write_json(tmp / "keypoints" / f"{iid}.json", record)
            write_png(tmp / "maps" / f"{iid}.png", pose_map(record))

        kept, rejected = process_each(prev["kept"], process, "pose", Rejected)
        require_min_images(kept, prev["min_images"], "pose", rejected)
        write_report(tmp, stage_report("pose", kept, rejected, min_images=prev["min_images"]))
        write_json(tmp / "manifest.json", common.manifest("pose", cfg, None, started))


if __name__ == "__main__":
    common.run(main)
