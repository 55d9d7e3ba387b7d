"""Rule `ingest`: album folder -> ingest/<subject>/ (working copies, given alpha, report)."""

import time
from pathlib import Path

from pfavatar.entry import common
from pfavatar.io.atomic import atomic_dir, write_json
from pfavatar.preprocess.ingest import IngestConfig, ingest_album
from pfavatar.preprocess.report import write_report


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--album", required=True)
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    common.start(args)
    cfg = common.parse_params(IngestConfig, args.params, "ingest")
    started = time.time()
    with atomic_dir(args.out) as tmp:
        report = ingest_album(Path(args.album), tmp, cfg)
        write_report(tmp, report)
        write_json(tmp / "manifest.json", common.manifest("ingest", cfg, None, started))
    common.log.info("ingest: %d kept, %d rejected", len(report["kept"]), len(report["rejected"]))


if __name__ == "__main__":
    common.run(main)
