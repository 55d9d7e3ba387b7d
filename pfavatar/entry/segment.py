"""Rule `segment`: ingest/<subject>/ -> segment/<subject>/ (masks, masked RGBA, report)."""

import time
from pathlib import Path

from pfavatar.entry import common
from pfavatar.io.atomic import atomic_dir, write_json
from pfavatar.io.images import read_png, write_png
from pfavatar.preprocess.report import process_each, read_report, require_min_images, stage_report, write_report
from pfavatar.preprocess.segment import Rejected, SegmentConfig, make_segmenter, masked_rgba, segment_photo


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--ingest", required=True)
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    common.start(args)
    cfg = common.parse_params(SegmentConfig, args.params, "segment")
    started = time.time()
    ingest = Path(args.ingest)
    prev = read_report(ingest)
    segmenter = make_segmenter(cfg)
    with atomic_dir(args.out) as tmp:

        def process(iid: str) -> None:
            rgb = read_png(ingest / "images" / f"{iid}.png")
            alpha_path = ingest / "alpha" / f"{iid}.png"
            alpha = read_png(alpha_path, "gray") / 255.0 if alpha_path.exists() else None
            mask = segment_photo(rgb, alpha, segmenter, cfg)
            write_png(tmp / "masks" / f"{iid}.png", mask.astype("uint8") * 255)
            write_png(tmp / "rgba" / f"{iid}.png", masked_rgba(rgb, mask, cfg.feather_px))

        kept, rejected = process_each(prev["kept"], process, "segment", Rejected)
        require_min_images(kept, prev["min_images"], "segment", rejected)
        write_report(tmp, stage_report("segment", kept, rejected, min_images=prev["min_images"]))
        write_json(tmp / "manifest.json", common.manifest("segment", cfg, None, started))


if __name__ == "__main__":
    common.run(main)
