"""Rule `prior_poses`: prior_poses/<n>_<size>_<seed>/ skeleton maps of random plausible poses (CPPL)."""

import time
from pathlib import Path

from pfavatar.body.config import BodyConfig, build_body
from pfavatar.body.prior_poses import write_prior_poses
from pfavatar.entry import common
from pfavatar.errors import InputError
from pfavatar.io.atomic import atomic_dir, write_json


def main(argv=None):
    p = common.parser(__doc__, threads=1)
    p.add_argument("--n", type=int, required=True, help="number of skeleton maps")
    p.add_argument("--size", type=int, required=True, help="square image size in pixels")
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    common.start(args)
    if args.n < 1 or not 64 <= args.size <= 2048:
        raise InputError(f"prior_poses: need n >= 1 and 64 <= size <= 2048, got n={args.n} size={args.size}")
    cfg = common.parse_params(BodyConfig, args.params, "body")
    started = time.time()
    body = build_body(cfg)
    with atomic_dir(args.out) as tmp:
        count = write_prior_poses(Path(tmp), body, args.n, args.size, args.seed, cfg)
        write_json(Path(tmp) / "manifest.json", common.manifest("prior_poses", cfg, args.seed, started, n=count, size=args.size))
    common.log.info("prior_poses: %d skeleton maps in %.1f s", count, time.time() - started)


if __name__ == "__main__":
    common.run(main)
