"""Rule `controlbooth`: personalize the pose-aware model on an album -> controlbooth/<subject>/.

Writes pytorch_lora_weights.safetensors (or unet/ + text_encoder/ for a full fine-tune), the
loss log per term (loss_log.json/.csv, loss_curves.png), the sample grid (samples.png) and
manifest.json. Resumable checkpoints live in --work (kept across a killed run).
"""

import json
import time
from pathlib import Path


from pfavatar.config import from_dict
from pfavatar.diffusion.backends import DiffusionConfig
from pfavatar.diffusion.controlbooth import ControlBooth, ControlBoothConfig
from pfavatar.diffusion.data import load_album, load_priors
from pfavatar.io.loss_log import write_loss_log
from pfavatar.body.config import BodyConfig
from pfavatar.diffusion.samples import sample_grid
from pfavatar.entry import common
from pfavatar.io.atomic import atomic_dir, write_json


def main(argv=None):
    p = common.parser(__doc__, threads=0)
    p.add_argument("--backend", required=True, help="resolved `diffusion` config as JSON")
    p.add_argument("--samples", required=True, help="prep/<subject>/samples.json")
    p.add_argument("--body", default="{}", help="resolved `body` config as JSON (sample-grid skeletons)")
    p.add_argument("--priors", default=None, help="prior set folder (needed unless lambda_cppl is 0)")
    p.add_argument("--data-root", default=".", help="folder the samples.json paths are relative to (results/)")
    p.add_argument("--work", required=True, help="checkpoint folder, kept across runs")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    common.start(args)
    cfg = common.parse_params(ControlBoothConfig, args.params, "controlbooth")
    backend = from_dict(DiffusionConfig, json.loads(args.backend), prefix="diffusion")
    started = time.time()
    meta = json.loads(Path(args.samples).read_text())
    album = load_album(Path(args.samples), Path(args.data_root), cfg.resolution, cfg.crop_margin, cfg.background, cfg.use_head_data)
    priors = load_priors(Path(args.priors), cfg.resolution) if cfg.lambda_cppl > 0 and args.priors else None
    trainer = ControlBooth(cfg, backend, album, priors)
    history = trainer.train(Path(args.work))
    with atomic_dir(args.out) as tmp:
        weights = trainer.save_weights(tmp)
        del trainer
        write_loss_log(history, tmp, "controlbooth")
        body = common.parse_params(BodyConfig, args.body, "body")
        prompts = sample_grid(backend, tmp, cfg, meta["token"], meta["class_word"], tmp / "samples.png", body=body)
        write_json(tmp / "manifest.json", common.manifest(
            "controlbooth", cfg, cfg.seed, started, backend=json.loads(args.backend), kind=cfg.finetune,
            weights=weights, token=meta["token"], class_word=meta["class_word"], steps=len(history),
            album_samples=len(album), head_samples=album.kinds.count("head"),
            priors=str(args.priors) if priors is not None else None, sample_prompts=prompts,
            final_loss={k: history[-1][k] for k in ("loss", "rec", "cppl")},
        ))
    common.clear_work(args.work)


if __name__ == "__main__":
    common.run(main)
