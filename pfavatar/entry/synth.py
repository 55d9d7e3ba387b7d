"""Rule `synth`: a synthetic OOTD album with 3D ground truth -> data/synth/<name>/ (under results/)."""

import time
from pathlib import Path

from pfavatar.names import check_subject_name
from pfavatar.entry import common
from pfavatar.io.atomic import atomic_dir, write_json
from pfavatar.synth.generator import album_seed, generate
from pfavatar.synth.config import SynthConfig


def main(argv=None):
    p = common.parser(__doc__, threads=1)
    p.add_argument("--name", required=True, help="album name (a safe identifier)")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    common.start(args)
    check_subject_name(args.name)
    cfg = common.parse_params(SynthConfig, args.params, "synth")
    started = time.time()
    with atomic_dir(args.out) as tmp:
        summary = generate(cfg, args.name, Path(tmp))
        write_json(Path(tmp) / "manifest.json", common.manifest("synth", cfg, album_seed(cfg, args.name), started, **summary))
    common.log.info("synth %s: %d photos in %.1f s (%s)", args.name, cfg.n_photos, time.time() - started, summary["description"])


if __name__ == "__main__":
    common.run(main)
