"""Reenactment accuracy on a synthetic walking video: joint error against the true poses, and jitter.

Makes the synthetic video of a synthetic album's subject (`pfavatar.synth.video`), runs the
reenactment front end on it (MediaPipe keypoints per frame, the album body fitter with the
subject's shape, One-Euro smoothing), and prints the mean root-relative joint error (OpenPose-18
keypoints in 3D, camera frame, metres) and the jitter (mean frame-to-frame acceleration, m/frame^2)
of the raw and the smoothed track, and of the truth. No avatar rendering (the rule does that).

    .venv/bin/python benchmarks/reenact_accuracy.py [--album results/data/synth/demo] [--seconds 2] [--fps 10]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import torch

from pfavatar.avatar.reenact import ReenactConfig, accuracy, detect, read_video, track
from pfavatar.body.anny_model import AnnyModel
from pfavatar.body.camera import Camera
from pfavatar.body.model import Pose
from pfavatar.synth.generator import load_body
from pfavatar.synth.video import SynthVideoConfig, generate_video


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--album", default="results/data/synth/demo")
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--fps", type=float, default=10.0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    body = load_body(args.album)  # the true shape: the fit error alone, not the album fit's shape error
    cfg = ReenactConfig()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        generate_video(Path(args.album), Path(tmp), SynthVideoConfig(seconds=args.seconds, fps=args.fps))
        truth = json.loads((Path(tmp) / "truth.json").read_text())
        frames, fps = read_video(Path(tmp) / "video.mp4", cfg.max_frames)
        t1 = time.perf_counter()
        kps = detect(frames, cfg.pose)
        t2 = time.perf_counter()
        tr = track(body, AnnyModel(), kps, truth["width"], truth["height"], cfg)
        t3 = time.perf_counter()
    acc = accuracy(body, tr, body, [Pose.from_json(f, body.joint_names) for f in truth["frames"]], Camera.from_json(truth["camera"]))
    print(f"video: {len(frames)} frames {truth['width']}x{truth['height']} at {fps:.0f} fps (made in {t1 - t0:.1f} s); "
          f"person found in {sum(k is not None for k in kps)}; keypoints {t2 - t1:.1f} s, fit + smoothing {t3 - t2:.1f} s")
    print(f"joint error (mean, root-relative, camera frame): raw {acc['raw_joint_error'] * 100:.1f} cm, "
          f"smoothed {acc['smooth_joint_error'] * 100:.1f} cm")
    print(f"jitter (mean |acceleration|, m/frame^2): raw {acc['raw_jitter']:.4f}, smoothed {acc['smooth_jitter']:.4f}, "
          f"truth {acc['truth_jitter']:.4f}")


if __name__ == "__main__":
    main()
