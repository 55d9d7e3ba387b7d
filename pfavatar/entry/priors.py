"""Rule `priors`: CPPL prior images from the frozen base model + ControlNet -> priors/<class>_<hash>/.

The skeleton maps come from --poses: the body model's prior_poses/<n>_<size>_<seed>/ (rule
prior_poses, `priors.poses: body`) or the user's folder named by `priors.poses`.
"""

import json
import time
from pathlib import Path


from pfavatar.config import from_dict
from pfavatar.diffusion.backends import DiffusionConfig
from pfavatar.diffusion.priors import PriorsConfig, generate_priors
from pfavatar.entry import common
from pfavatar.io.atomic import atomic_dir, write_json


def _poses_provenance(folder: Path) -> dict:
    """What made the skeleton maps: the folder and, for the body model's, its manifest's config."""
    out = {"folder": str(folder)}
    man = folder / "manifest.json"
    if man.is_file():
        try:
            m = json.loads(man.read_text())
        except ValueError:
            return out
        out.update({k: m[k] for k in ("stage", "config_hash", "config", "seed", "n", "size") if k in m})
    return out


def main(argv=None):
    p = common.parser(__doc__, threads=0)
    p.add_argument("--backend", required=True, help="resolved `diffusion` config as JSON")
    p.add_argument("--class-word", required=True)
    p.add_argument("--pose-conditioning", choices=("true", "false"), default="true")
    p.add_argument("--poses", default=None, help="skeleton-map folder (default: priors.poses unless it is `body`)")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    common.start(args)
    cfg = common.parse_params(PriorsConfig, args.params, "priors")
    backend = from_dict(DiffusionConfig, json.loads(args.backend), prefix="diffusion")
    pose = args.pose_conditioning == "true"
    poses = Path(args.poses) if args.poses else None
    started = time.time()
    with atomic_dir(args.out) as tmp:
        items = generate_priors(cfg, backend, args.class_word, pose, tmp, poses_dir=poses)
        write_json(tmp / "manifest.json", common.manifest(
            "priors", cfg, cfg.seed, started, backend=json.loads(args.backend), class_word=args.class_word,
            pose_conditioning=pose, images=len(items), poses=_poses_provenance(poses or Path(cfg.poses)),
        ))


if __name__ == "__main__":
    common.run(main)
