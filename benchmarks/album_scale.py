"""Memory and cost per step of the album term as the album grows (12 vs 50 photos).

Generates a synthetic album of N photos at the working resolution (384 x 512), uses its true
poses and cameras (the fit's cost is not measured here), builds the album term and runs
BoothAvatar steps with the album term only (no SDS), in a fresh process per album size so the
peak resident memory is the album's own. Prints one JSON line per size.

    python benchmarks/album_scale.py --photos 12 50 --steps 30
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path



def one(n: int, steps: int, work: Path) -> dict:
    import numpy as np
    import torch

    from pfavatar.avatar.album_term import AlbumTerm
    from pfavatar.avatar.trainer import BoothAvatar, BoothAvatarConfig
    from pfavatar.body.anny_model import AnnyModel
    from pfavatar.body.album_fit import AlbumFit
    from pfavatar.config import from_dict
    from pfavatar.nerf.config import NerfConfig
    from pfavatar.synth.generator import album_samples, generate, ground_truth_fit
    from pfavatar.synth.config import SynthConfig

    torch.set_num_threads(2)
    out = work / "data" / f"album{n}"
    out.mkdir(parents=True)
    t0 = time.time()
    generate(SynthConfig(n_photos=n, texture_size=512, supersample=1), f"album{n}", out)
    gen_s = time.time() - t0
    samples = album_samples(out, work)
    ids = [s["id"] for s in samples["samples"]]
    (work / "samples.json").write_text(json.dumps(samples))
    fit = AlbumFit.from_json(ground_truth_fit(out, ids), AnnyModel())
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    cfg = from_dict(BoothAvatarConfig, {"weights": {"sds": 0.0}, "train": {"steps": steps}}, "boothavatar")
    nerf = from_dict(NerfConfig, {"field": {"hash_grid": {"n_levels": 12, "log2_table_size": 15, "max_resolution": 512},
                                            "hidden_dim": 32}}, "nerf")
    t0 = time.time()
    term = AlbumTerm.build(work / "samples.json", work, fit, cfg.album)
    build_s = time.time() - t0
    trainer = BoothAvatar(cfg, nerf, fit.body, album=term)
    times = []
    for step in range(steps):
        t0 = time.time()
        trainer.train_step(step, steps)
        times.append(time.time() - t0)
    return {"photos": n, "photos_used": len(term.entries), "album_term_mb": round(term.nbytes() / 1e6, 1),
            "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
            "rss_before_album_mb": round(rss0, 1), "build_s": round(build_s, 1), "generate_s": round(gen_s, 1),
            "s_per_step_median": round(float(np.median(times[3:])), 3), "steps": steps}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--photos", type=int, nargs="+", default=[12, 50])
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one is not None:
        with tempfile.TemporaryDirectory() as tmp:
            print(json.dumps(one(args.one, args.steps, Path(tmp))), flush=True)
        return
    for n in args.photos:
        subprocess.run([sys.executable, __file__, "--one", str(n), "--steps", str(args.steps)], check=True)


if __name__ == "__main__":
    main()
