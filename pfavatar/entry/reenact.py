"""Rule `reenact`: a video drives the avatar -> reenact/<subject>/<video>/.

avatar.mp4 (the avatar in the video's poses, seen by the video's camera), side_by_side.mp4
(source | detected skeleton | avatar), poses.json (per frame: person detected, the fitted and
the smoothed pose and camera), accuracy.json for synthetic videos (joint error and jitter
against the true poses, raw and smoothed), manifest.json.
"""

import json
import time
from pathlib import Path

import cv2
import numpy as np

from pfavatar.avatar.saved import load_avatar
from pfavatar.avatar.reenact import ReenactConfig, accuracy, detect, read_video, render_track, track
from pfavatar.body.camera import Camera
from pfavatar.body.config import BodyConfig, body_model
from pfavatar.body.model import CanonicalPose, Pose
from pfavatar.config import from_dict
from pfavatar.entry import common
from pfavatar.io.atomic import atomic_dir, write_json
from pfavatar.nerf.config import NerfConfig
from pfavatar.nerf.export import write_video
from pfavatar.pose.openpose import draw_skeleton


def _fit(img: np.ndarray, h: int) -> np.ndarray:
    return cv2.resize(img, (max(2, round(img.shape[1] * h / img.shape[0])), h), interpolation=cv2.INTER_AREA)


def main(argv=None):
    p = common.parser(__doc__, threads=0)
    p.add_argument("--nerf", required=True, help="resolved `nerf` config as JSON")
    p.add_argument("--body", required=True, help="resolved `body` config as JSON")
    p.add_argument("--avatar", required=True, help="avatar/<subject>")
    p.add_argument("--video", required=True, help="the video file")
    p.add_argument("--truth", default="", help="truth.json of a synthetic video (for accuracy.json)")
    p.add_argument("--out", required=True)
    common.add_device(p)
    args = p.parse_args(argv)
    common.start(args)
    cfg = common.parse_params(ReenactConfig, args.params, "reenact")
    nerf_cfg = from_dict(NerfConfig, json.loads(args.nerf), prefix="nerf")
    body_cfg = from_dict(BodyConfig, json.loads(args.body), prefix="body")
    started = time.time()
    avatar = load_avatar(Path(args.avatar), body_cfg, common.device(args.device))
    frames, fps = read_video(args.video, cfg.max_frames)
    H, W = frames[0].shape[:2]
    keypoints = detect(frames, cfg.pose)
    common.log.info("%s: %d frames %dx%d at %.1f fps, a person in %d", args.video, len(frames), W, H, fps,
                    sum(k is not None for k in keypoints))
    tr = track(avatar.body, body_model(body_cfg), keypoints, W, H, cfg)
    rendered = render_track(avatar, tr, cfg.size, nerf_cfg.render, cfg)
    acc = None
    if args.truth:
        truth = json.loads(Path(args.truth).read_text())
        truth_body = body_model(body_cfg).build(truth["body"]["shape"], CanonicalPose(**truth["body"]["canonical"]))
        acc = accuracy(avatar.body, tr, truth_body, [Pose.from_json(f, truth_body.joint_names) for f in truth["frames"]],
                       Camera.from_json(truth["camera"]))
        common.log.info("accuracy: %s", acc)
    h = rendered[0].shape[0]
    side = []
    for f, k, r in zip(frames, keypoints, rendered):
        skel = draw_skeleton(k if k is not None else np.zeros((18, 3)), H, W).astype(np.float32) / 255
        side.append(np.concatenate([_fit(f.astype(np.float32) / 255, h), _fit(skel, h), r], axis=1))
    with atomic_dir(args.out) as tmp:
        write_video(tmp / "avatar.mp4", rendered, round(fps))
        write_video(tmp / "side_by_side.mp4", [s[:, : s.shape[1] // 2 * 2] for s in side], round(fps))
        names = avatar.body.joint_names
        write_json(tmp / "poses.json", {"fps": fps, "width": W, "height": H, "frames": [
            {"frame": i, "person": d, "pose": sp.to_json(names), "camera": sc.to_json(), "fitted_pose": rp.to_json(names),
             "fitted_camera": rc.to_json()}
            for i, (d, (rp, rc), (sp, sc)) in enumerate(zip(tr.detected, tr.raw, tr.smooth))]})
        if acc is not None:
            write_json(tmp / "accuracy.json", acc)
        write_json(tmp / "manifest.json", common.manifest("reenact", cfg, None, started, video=args.video, frames=len(frames),
                                                          accuracy=acc))


if __name__ == "__main__":
    common.run(main)
