"""How the pose detector draws a turned torso: its shoulders farther apart than they project.

BlazePose (through `pfavatar.preprocess.pose`) leans towards a square-on body. On synthetic
albums, whose true keypoints are the model's, it draws the shoulders of a chest turned from
the camera farther apart than the model's shoulders project, by `SHOULDER_WIDENING` x
|sin 2 theta| x the torso's 2D length (theta: the chest's turn from square-on; nothing at 0 or
90 degrees, about 7 % of the true shoulder width at 45). Read as pose, those wider shoulders
turn the fitted body squarer to the camera: the fits' signed obliquity error was -5 to -7
degrees for bodies turned 20-90 degrees, and it vanished when the same fits were given the
true keypoints. The album fit therefore widens the model's projected shoulders the same way
before comparing them with the detector's (`widened_shoulders`). The hips show no such
widening, and the detector's 3D world keypoints lean the same way, so they cannot correct it.

`calibrate` measures the factor on synthetic albums, where every photo's true pose and camera
are known; `python -m pfavatar.body.detector_convention <results> <subject>...` prints it from a
results folder's `data/synth/<subject>` albums and `pose/<subject>` detections.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

R_SHOULDER, L_SHOULDER, R_HIP, L_HIP = 2, 5, 8, 11
# Measured by `calibrate` on 24 synthetic albums of the demo profile (cal_1-cal_24: neither synth5
# nor the albums the fit is judged on), the 226 photos whose shoulders and hips the detector
# reports: 0.0351 (halves cal_1-12 and cal_13-24: 0.0337 and 0.0366).
SHOULDER_WIDENING = 0.035
MIN_CONFIDENCE = 0.3  # the fit's keypoint confidence floor
MIN_TURN = 0.5  # photos whose |sin 2 theta| reaches this measure the factor (near 0 the ratio is noise)


def turn_factor(front: torch.Tensor) -> torch.Tensor:
    """(...,) |sin 2 theta| of a body part whose front, in camera axes, is `front` (..., 3):
    theta its turn from square-on about the vertical (0 facing the camera or away, 1 at 45
    degrees, 0 in profile); smoothed at 0 so that it has a gradient."""
    x, z = front[..., 0], front[..., 2]
    s = 2.0 * x * z / (x.square() + z.square()).clamp(min=1e-9)
    return (s.square() + 1e-4).sqrt()


def widened_shoulders(pix: torch.Tensor, chest_front: torch.Tensor, widening: float = SHOULDER_WIDENING) -> torch.Tensor:
    """Projected OpenPose-18 keypoints (B, 18, 2) with the shoulders moved apart along their
    line to where the detector would draw them, given the chest's front in camera axes (B, 3):
    `widening` x |sin 2 theta| x the torso's 2D length (mid-shoulders to mid-hips) in all. The
    neck, their midpoint, stays."""
    sh = pix[:, L_SHOULDER] - pix[:, R_SHOULDER]
    u = sh / sh.norm(dim=-1, keepdim=True).clamp(min=1e-6)
    torso = ((pix[:, R_HIP] + pix[:, L_HIP]) - (pix[:, R_SHOULDER] + pix[:, L_SHOULDER])).norm(dim=-1) / 2
    half = (0.5 * widening * turn_factor(chest_front) * torso)[:, None] * u
    out = pix.clone()
    out[:, R_SHOULDER] = pix[:, R_SHOULDER] - half
    out[:, L_SHOULDER] = pix[:, L_SHOULDER] + half
    return out


def shoulder_excess(true_pix: np.ndarray, detected: np.ndarray) -> float:
    """How much farther apart the detector drew the shoulders than the true ones project (along
    the true shoulder line), in units of the true torso's 2D length."""
    u = true_pix[L_SHOULDER] - true_pix[R_SHOULDER]
    width = float(np.linalg.norm(u))
    torso = float(np.linalg.norm((true_pix[R_HIP] + true_pix[L_HIP] - true_pix[R_SHOULDER] - true_pix[L_SHOULDER]) / 2))
    return float((detected[L_SHOULDER, :2] - detected[R_SHOULDER, :2]) @ (u / max(width, 1e-9)) - width) / max(torso, 1e-9)


def calibrate(albums: list[tuple[Path, Path]]) -> dict:
    """The shoulder widening measured on synthetic albums [(album dir, pose-stage dir)]: the median,
    over photos whose chest is turned enough (|sin 2 theta| >= MIN_TURN) and whose shoulders and
    hips the detector reports, of the shoulders' excess over |sin 2 theta|. Returns the factor,
    the number of photos and the median excess of near-frontal photos (which should be ~0)."""
    from pfavatar.body.anny_model import AnnyModel
    from pfavatar.body.model import CanonicalPose
    from pfavatar.body.world import FRONT
    from pfavatar.synth.generator import photo_pose

    model = AnnyModel()
    turned, frontal = [], []
    for album, det_dir in albums:
        spec = json.loads((album / "gt" / "subject.json").read_text())["body"]
        body = model.build(spec["shape"], CanonicalPose(**spec["canonical"]))
        for pid, (pose, cam) in photo_pose(album, body).items():
            det_file = det_dir / "keypoints" / f"{pid}.json"
            if not det_file.is_file():
                continue
            det = np.asarray(json.loads(det_file.read_text())["body"], dtype=np.float64)
            if (det[[R_SHOULDER, L_SHOULDER, R_HIP, L_HIP], 2] < MIN_CONFIDENCE).any():
                continue
            posed = body.pose(pose)
            pix, _ = cam.project(body.keypoints(posed)[0].numpy().astype(np.float64))
            chest = cam.w2c[:3, :3] @ posed.transforms[body.joint_index("spine3")][:3, :3] @ torch.tensor(FRONT, dtype=torch.float32)
            s = float(turn_factor(chest.double()))
            excess = shoulder_excess(pix, det)
            (turned if s >= MIN_TURN else frontal).append((excess, s))
    if not turned:
        raise ValueError("no photo of a turned chest with both shoulders and hips detected in the calibration albums")
    return {"shoulder_widening": float(np.median([e / s for e, s in turned])), "photos": len(turned) + len(frontal),
            "turned_photos": len(turned), "frontal_median_excess": float(np.median([e for e, _ in frontal])) if frontal else None}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results", type=Path, help="a results folder holding data/synth/<subject> and pose/<subject>")
    ap.add_argument("subjects", nargs="+")
    args = ap.parse_args(argv)
    print(json.dumps(calibrate([(args.results / "data" / "synth" / s, args.results / "pose" / s) for s in args.subjects]), indent=1))


if __name__ == "__main__":
    main()
