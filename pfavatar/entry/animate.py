"""Rule `animate`: the finished avatar performing a motion -> animate/<subject>/<motion>/.

video.mp4 (H.264), frames/frame_NNNN.png, poses.json (the rendered pose sequence, the
project's motion JSON), manifest.json.
"""

import json
import time
from pathlib import Path

from pfavatar.avatar.animation import AnimateConfig, animate
from pfavatar.avatar.saved import load_avatar
from pfavatar.io.images import write_png
from pfavatar.body.config import BodyConfig
from pfavatar.body.motion import Motion
from pfavatar.body.motion_formats import load_motion
from pfavatar.config import from_dict
from pfavatar.entry import common
from pfavatar.io.atomic import atomic_dir, write_json
from pfavatar.nerf.config import NerfConfig
from pfavatar.nerf.export import write_video


def main(argv=None):
    p = common.parser(__doc__, threads=0)
    p.add_argument("--nerf", required=True, help="resolved `nerf` config as JSON")
    p.add_argument("--body", required=True, help="resolved `body` config as JSON")
    p.add_argument("--avatar", required=True, help="avatar/<subject>")
    p.add_argument("--motion", required=True, help="'walk' or a .bvh / .npz / .json motion file")
    p.add_argument("--out", required=True)
    common.add_device(p)
    args = p.parse_args(argv)
    common.start(args)
    cfg = common.parse_params(AnimateConfig, args.params, "animate")
    nerf_cfg = from_dict(NerfConfig, json.loads(args.nerf), prefix="nerf")
    body_cfg = from_dict(BodyConfig, json.loads(args.body), prefix="body")
    started = time.time()
    avatar = load_avatar(Path(args.avatar), body_cfg, common.device(args.device))
    motion = load_motion(args.motion, avatar.body, cfg.fps)
    common.log.info("motion %s: %d frames at %.1f fps (%.2f s)", args.motion, len(motion.poses), motion.fps, motion.duration)
    frames, poses = animate(avatar, motion, cfg, nerf_cfg.render)
    with atomic_dir(args.out) as tmp:
        write_video(tmp / "video.mp4", frames, round(cfg.fps))
        (tmp / "frames").mkdir()
        for i, f in enumerate(frames):
            write_png(tmp / "frames" / f"frame_{i:04d}.png", f)
        write_json(tmp / "poses.json", Motion(poses, cfg.fps, motion.name).to_json(avatar.body.joint_names))
        write_json(tmp / "manifest.json", common.manifest("animate", cfg, None, started, motion=args.motion,
                                                          frames=len(frames), seconds_per_frame=(time.time() - started) / len(frames)))


if __name__ == "__main__":
    common.run(main)
