"""Skeleton maps from 3D: the body's OpenPose keypoints seen from a camera, self-occlusion culled,
drawn with THE drawing function `pfavatar.pose.openpose.draw_skeleton` (the one the photos'
pose maps use, so ControlBooth trains on what BoothAvatar conditions on).

Culling: most keypoints are joints INSIDE the body, so testing the keypoint itself against a
depth buffer would hide them all. Each keypoint is instead stood for by its anchor vertices
(the surface around it: `Body.keypoint_anchors`); the body's depth is rasterized into the
camera (at most `OCCLUSION_RES` px), an anchor is visible when nothing lies in front of it,
and the keypoint is visible when at least `MIN_VISIBLE_FRACTION` of its anchors are. So the
far shoulder in a side view (behind the torso) and the nose seen from behind are culled,
while joints inside the limbs facing the camera stay. The neck (the mean of the shoulders)
is visible with either shoulder. Keypoints behind the camera or outside the image drop too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from pfavatar.body.camera import Camera
from pfavatar.body.model import Body, PosedBody
from pfavatar.body.raster import rasterize
from pfavatar.pose.openpose import draw_skeleton

OCCLUSION_RES = 256
DEPTH_TOLERANCE_M = 0.02
MIN_VISIBLE_FRACTION = 0.1
NECK, R_SHOULDER, L_SHOULDER = 1, 2, 5


@dataclass
class Skeleton2D:
    """OpenPose keypoints in pixels: body (18, 3) and hands (2, 21, 3) [left, right] or None;
    confidence 1 = visible, 0 = culled."""

    body: np.ndarray
    hands: np.ndarray | None

    def to_json(self, width: int, height: int) -> dict:
        def rows(a):
            return [[round(float(x), 2), round(float(y), 2), float(c)] for x, y, c in a]

        return {
            "width": width, "height": height, "body": rows(self.body),
            "hands": None if self.hands is None else {"left": rows(self.hands[0]), "right": rows(self.hands[1])},
        }


def project_keypoints(body: Body, camera: Camera, posed: PosedBody | None = None, cull: bool = True) -> Skeleton2D:
    """Project the (posed or canonical) body's keypoints into `camera`, culling hidden ones."""
    kp, hands = body.keypoints(posed)
    pts = kp if hands is None else torch.cat([kp, hands.reshape(-1, 3)])
    pix, depth = camera.project(pts)
    conf = (depth > 1e-3).float()
    inside = (pix[:, 0] >= 0) & (pix[:, 0] < camera.width) & (pix[:, 1] >= 0) & (pix[:, 1] < camera.height)
    conf = conf * inside.float()
    if cull:
        verts = body.vertices if posed is None else posed.vertices
        s = min(1.0, OCCLUSION_RES / max(camera.width, camera.height))
        small = camera.resized(max(1, round(camera.width * s)), max(1, round(camera.height * s))) if s < 1 else camera
        frags = rasterize(small, verts, body.faces)
        vpix, vdepth = small.project(verts)
        vx = vpix[:, 0].floor().long().clamp(0, small.width - 1)
        vy = vpix[:, 1].floor().long().clamp(0, small.height - 1)
        zbuf = frags.depth[vy, vx]
        seen = (frags.face[vy, vx] < 0) | (vdepth <= zbuf + DEPTH_TOLERANCE_M)
        idx, valid = body.keypoint_anchors()
        frac = (seen[idx] & valid).sum(1).float() / valid.sum(1).float()
        visible = frac >= MIN_VISIBLE_FRACTION
        visible[NECK] = visible[R_SHOULDER] | visible[L_SHOULDER]
        conf = conf * visible.float()
    out = torch.cat([pix, conf[:, None]], dim=1).numpy().astype(np.float64)
    out[out[:, 2] <= 0, :2] = 0.0
    body18 = out[:18]
    hands_out = out[18:].reshape(2, 21, 3) if hands is not None else None
    return Skeleton2D(body18, hands_out)


def skeleton_map(body: Body, camera: Camera, posed: PosedBody | None = None, hands: bool = True) -> tuple[np.ndarray, Skeleton2D]:
    """The ControlNet skeleton image (H, W, 3) uint8 of the body seen from `camera`, and its keypoints."""
    sk = project_keypoints(body, camera, posed)
    hand_pair = (sk.hands[0], sk.hands[1]) if (hands and sk.hands is not None) else None
    return draw_skeleton(sk.body, camera.height, camera.width, hands=hand_pair), sk
