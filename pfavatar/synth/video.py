"""Synthetic videos with ground-truth poses: a synthetic album's subject walking past a fixed camera.

`data/synth_video/<album>/<video>/`: video.mp4 (what reenactment reads like a user's video) and
truth.json: fps, frame size, the camera (`Camera.to_json`), the subject's body, and per frame the
true pose (`Pose.to_json`). The subject, outfit texture and body are the album's own, so the
album's avatar can be compared frame by frame with the truth.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import cv2
import numpy as np
import torch
from annotated_types import Ge, Interval

from pfavatar.body.camera import Camera
from pfavatar.body.walk import anny_walk
from pfavatar.body.raster import Light, render_mesh
from pfavatar.config import FieldOfView, NonNegativeInt, Positive
from pfavatar.io.atomic import write_json
from pfavatar.nerf.export import write_video
from pfavatar.synth.generator import load_body
from pfavatar.synth.scene import background


@dataclass(frozen=True)
class SynthVideoConfig:
    """The walking video of a synthetic album's subject."""

    seconds: Annotated[float, Interval(ge=0.2, le=60)] = 2.0  # video length (the walk cycle loops, moving on)
    fps: Annotated[float, Interval(ge=1, le=60)] = 10.0  # frames per second
    width: Annotated[int, Ge(32)] = 320  # frame width (px)
    height: Annotated[int, Ge(32)] = 256  # frame height (px)
    azimuth_deg: Annotated[float, Interval(ge=-360, le=360)] = 50.0  # camera direction from the middle of the walk (0 = in front of the walker)
    distance: Positive = 4.5  # camera distance from the middle of the walk (m)
    fov_deg: FieldOfView = 40.0  # vertical field of view
    seed: NonNegativeInt = 0  # background clutter


def generate_video(album: Path, out: Path, cfg: SynthVideoConfig = SynthVideoConfig()) -> dict:
    """Write video.mp4 and truth.json of the album's subject walking into the folder `out`."""
    album = Path(album)
    body = load_body(album)
    texture = torch.from_numpy(cv2.cvtColor(cv2.imread(str(album / "gt" / "texture.png")), cv2.COLOR_BGR2RGB).astype(np.float32) / 255)
    motion = anny_walk(body, cfg.fps).resampled(cfg.fps, cfg.seconds)
    roots = np.stack([p.translation.numpy() for p in motion.poses])
    middle = 0.5 * (roots.min(0) + roots.max(0))
    top = float(body.vertices[:, 1].max())
    cam = Camera.orbit(cfg.azimuth_deg, 3.0, cfg.distance, cfg.fov_deg, cfg.width, cfg.height,
                       target=(float(middle[0]), 0.5 * top, float(middle[2])))
    d = -cam.c2w[:3, 2].numpy() + np.array([0.0, 0.6, 0.0])
    light = Light(tuple(float(v) for v in d), ambient=0.6, diffuse=0.45)
    bg = background(np.random.default_rng(cfg.seed), cfg.width, cfg.height)
    frames = []
    for pose in motion.poses:
        r = render_mesh(cam, body.pose(pose).vertices, body.faces, uv=body.uv, uv_faces=body.uv_faces, texture=texture,
                        light=light, background=bg, supersample=2)
        frames.append(r.rgb)
    out.mkdir(parents=True, exist_ok=True)
    write_video(out / "video.mp4", frames, round(cfg.fps))
    subject = json.loads((album / "gt" / "subject.json").read_text())
    write_json(out / "truth.json", {"fps": cfg.fps, "width": cfg.width, "height": cfg.height, "camera": cam.to_json(),
                                    "body": subject["body"], "motion": "walk",
                                    "frames": [p.to_json(body.joint_names) for p in motion.poses]})
    return {"frames": len(frames), "fps": cfg.fps}
