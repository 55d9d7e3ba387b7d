"""Rule `evaluate_samples` (stage 1, the paper's Table 1): ControlBooth samples in novel poses
against the album -> evaluate/samples/<subject>/.

For each of `controlbooth.sample_views` (front, side, back, A-pose: the body model's skeletons,
not the album's poses) `evaluate.samples_per_view` samples with their own seeds, from the
personalized weights and from the base model (LoRA off; same prompts, seeds, pose maps).
Writes personalized/*.png, base/*.png, evaluation.json (CLIP-I / DINO / CLIP-T, body and head,
for both; figures of unavailable metrics are null with the reason under "unavailable") and
manifest.json.
"""

import json
import time
from pathlib import Path

import numpy as np

from pfavatar.body.config import BodyConfig
from pfavatar.config import from_dict
from pfavatar.diffusion import skeletons
from pfavatar.diffusion.backends import DiffusionConfig
from pfavatar.diffusion.controlbooth import ControlBoothConfig
from pfavatar.diffusion.samples import VIEW_PHRASES, novel_pose_samples
from pfavatar.entry import common
from pfavatar.evaluate.album_refs import album_items
from pfavatar.evaluate.identity import identity_scores
from pfavatar.evaluate.models import EvaluateConfig, load_networks
from pfavatar.io.atomic import atomic_dir, write_json
from pfavatar.io.images import write_png


def main(argv=None):
    p = common.parser(__doc__, threads=0)
    p.add_argument("--controlbooth-params", required=True, help="resolved `controlbooth` config as JSON")
    p.add_argument("--backend", required=True, help="resolved `diffusion` config as JSON")
    p.add_argument("--body", default="{}", help="resolved `body` config as JSON (the skeletons)")
    p.add_argument("--controlbooth", required=True, help="controlbooth/<subject> (the personalized weights)")
    p.add_argument("--samples", required=True, help="prep/<subject>/samples.json")
    p.add_argument("--data-root", default=".", help="folder the samples.json paths are relative to (results/)")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    common.start(args)
    started = time.time()
    cfg = common.parse_params(EvaluateConfig, args.params, "evaluate")
    cb = common.parse_params(ControlBoothConfig, args.controlbooth_params, "controlbooth")
    backend = from_dict(DiffusionConfig, json.loads(args.backend), prefix="diffusion")
    body = from_dict(BodyConfig, json.loads(args.body), prefix="body")
    meta = json.loads(Path(args.samples).read_text())
    views = skeletons.grid_skeletons_keypoints(cb.resolution, cb.sample_views, body) * cfg.samples_per_view
    phrases = [VIEW_PHRASES.get(name, name) for name, _, _ in views]
    prompts = [cb.sample_prompt.format(token=meta["token"], class_word=meta["class_word"], view=v) for v in phrases]
    maps = np.stack([m for _, m, _ in views])
    pers, base = novel_pose_samples(backend, Path(args.controlbooth), cb, prompts, maps, cfg.sample_seed)
    album = album_items(Path(args.samples), Path(args.data_root))
    networks = load_networks(cfg, families=("clip", "dino"), device=common.backend_device(args.backend))
    evaluation = {"unavailable": networks.unavailable, "pose_conditioning": cb.pose_conditioning,
                  "backend": backend.base_model, "prompts": prompts}
    with atomic_dir(args.out) as tmp:
        for name, images in (("personalized", pers), ("base", base)):
            (tmp / name).mkdir()
            items = []
            for i, ((view, _, kp), img, phrase) in enumerate(zip(views, images, phrases)):
                write_png(tmp / name / f"{i:02d}_{view}.png", img)
                items.append({"image": img, "keypoints": kp, "prompt": cfg.prompt.format(class_word=meta["class_word"], view=phrase),
                              "head_prompt": cfg.head_prompt.format(class_word=meta["class_word"])})
            evaluation[name] = identity_scores(networks, items, album, cfg)
        write_json(tmp / "evaluation.json", evaluation)
        write_json(tmp / "manifest.json", common.manifest("evaluate_samples", cfg, cfg.sample_seed, started))
    common.log.info("stage-1 identity: %s", {k: evaluation[k] for k in ("personalized", "base")})


if __name__ == "__main__":
    common.run(main)
