"""The finished avatar as something to pose: its canonical field, occupancy grid and fitted body.

`load_avatar(avatar/<subject>)` (`pfavatar.avatar.saved`) rebuilds them from the render stage's files alone (the body's
shape and canonical pose are in the checkpoint's sidecar); `render_posed` renders one pose
from one camera through `pfavatar.avatar.posed`. Animation, reenactment and the rigged GLB
all start here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

import numpy as np
import torch
from annotated_types import Interval

from pfavatar.avatar.posed import PosedRenderConfig, posed_avatar
from pfavatar.avatar.saved import Avatar
from pfavatar.body.model import Body, Pose
from pfavatar.config import Elevation, FieldOfView, Fraction, NonNegative, Positive
from pfavatar.nerf.config import RenderConfig
from pfavatar.nerf.render import render


@torch.no_grad()
def render_posed(avatar: Avatar, pose: Pose, camera, render_cfg: RenderConfig, posed_cfg: PosedRenderConfig,
                 bg=(1.0, 1.0, 1.0)) -> dict:
    """rgb (H, W, 3) over `bg` and opacity (H, W), numpy, of the avatar in `pose` seen by `camera`."""
    field, occ = posed_avatar(avatar.field, avatar.occupancy, avatar.body, pose, posed_cfg)
    out = render(field, occ, camera, bg_color=torch.tensor(bg, dtype=torch.float32), cfg=render_cfg)
    return {"rgb": out["rgb"].clamp(0, 1).cpu().numpy(), "opacity": out["opacity"].clamp(0, 1).cpu().numpy()}


@dataclass(frozen=True)
class FollowCameraConfig:
    """A camera that follows the body: fixed direction and distance, aimed at the moving pelvis."""

    azimuth_deg: Annotated[float, Interval(ge=-360, le=360)] = 30.0  # 0 = in front of the body's canonical facing (+Z), 90 = its left side
    elevation_deg: Elevation = 5.0  # above the target
    distance: Positive = 3.2  # metres from the target
    fov_deg: FieldOfView = 40.0  # vertical field of view
    smoothing: Annotated[float, Interval(ge=0, lt=1)] = 0.8  # share of the previous target kept each frame (damps the pelvis' bob and sway)


def follow_cameras(body: Body, poses: list[Pose], size: int, cfg: FollowCameraConfig) -> list:
    """One camera per pose, aimed at the (smoothed) pelvis at half the body's height."""
    from pfavatar.body.camera import Camera

    height = 0.5 * float(body.vertices[:, 1].max())
    cams, target = [], None
    for pose in poses:
        pelvis = body.transforms(pose)[0, :3, 3].numpy() + body.joints[0].numpy()
        now = np.array([pelvis[0], height, pelvis[2]])
        target = now if target is None else cfg.smoothing * target + (1 - cfg.smoothing) * now
        cams.append(Camera.orbit(cfg.azimuth_deg, cfg.elevation_deg, cfg.distance, cfg.fov_deg, size, size, tuple(target)))
    return cams


@dataclass(frozen=True)
class AnimateConfig:
    """animate/<subject>/<motion>: `walk` (Anny's walk cycle) or data/<subject>/motions/<motion>.{bvh,npz,json}."""

    size: Annotated[int, Interval(ge=16, le=2048)] = 512  # frame width and height (px)
    fps: Annotated[float, Interval(ge=1, le=60)] = 15.0  # frames per second of the video (the motion is resampled to it)
    seconds: NonNegative = 2.0  # length of the video: the motion loops (moving on) or is cut; 0 = the motion's own length
    camera: FollowCameraConfig = field(default_factory=FollowCameraConfig)
    posed: PosedRenderConfig = field(default_factory=PosedRenderConfig)
    background: tuple[Fraction, Fraction, Fraction] = (1.0, 1.0, 1.0)  # RGB in [0, 1]


def animate(avatar: Avatar, motion, cfg: AnimateConfig, render_cfg: RenderConfig) -> tuple[list[np.ndarray], list[Pose]]:
    """Frames (H, W, 3) float in [0, 1] of the avatar performing `motion`, and the poses rendered."""
    import logging

    from tqdm import tqdm

    motion = motion.resampled(cfg.fps, cfg.seconds or None)
    size = cfg.size + cfg.size % 2  # H.264 needs even sizes
    cams = follow_cameras(avatar.body, motion.poses, size, cfg.camera)
    frames = []
    for pose, cam in tqdm(list(zip(motion.poses, cams)), desc="frames", mininterval=5):
        frames.append(render_posed(avatar, pose, cam, render_cfg, cfg.posed, cfg.background)["rgb"])
    logging.getLogger(__name__).info("rendered %d frames at %d px", len(frames), size)
    return frames, motion.poses
