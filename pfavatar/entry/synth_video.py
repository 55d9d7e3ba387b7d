"""Rule `synth_video`: a synthetic album's subject walking, with true poses -> data/synth_video/<album>/<video>/."""

import time
from pathlib import Path

from pfavatar.entry import common
from pfavatar.io.atomic import atomic_dir, write_json
from pfavatar.synth.video import SynthVideoConfig, generate_video


def main(argv=None):
    p = common.parser(__doc__, threads=1)
    p.add_argument("--album", required=True, help="data/synth/<album> (its gt/ holds the subject)")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    common.start(args)
    cfg = common.parse_params(SynthVideoConfig, args.params, "synth_video")
    started = time.time()
    with atomic_dir(args.out) as tmp:
        summary = generate_video(Path(args.album), Path(tmp), cfg)
        write_json(Path(tmp) / "manifest.json", common.manifest("synth_video", cfg, cfg.seed, started, **summary))


if __name__ == "__main__":
    common.run(main)
