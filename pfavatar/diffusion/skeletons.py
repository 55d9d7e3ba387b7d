"""Skeleton maps of random and fixed body poses seen from cameras, for CPPL priors and sample grids.

A minimal 3D OpenPose-18 stick figure in the world convention (metres, +Y up, facing +Z, left
+X), posed by shoulder/elbow/hip/knee angles, projected with `pfavatar.body.camera.Camera`
and drawn with THE drawing function `pfavatar.pose.openpose.draw_skeleton`. It stands in for
(and is replaced by) the body model's skeleton-map rule: `priors.poses` can name that rule's
folder of skeleton PNGs instead. The nose and eyes seen from behind and the far eye and ear in
profile are culled, as a detector would miss them.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from pfavatar.body.camera import Camera
from pfavatar.errors import InputError
from pfavatar.pose.openpose import draw_skeleton

# Canonical joints that do not depend on the limb angles (x, y, z in metres).
_HEAD = {
    0: (0.0, 1.60, 0.10), 1: (0.0, 1.45, 0.0), 14: (-0.035, 1.64, 0.085), 15: (0.035, 1.64, 0.085),
    16: (-0.075, 1.62, 0.0), 17: (0.075, 1.62, 0.0),
}
_SHOULDER_X, _SHOULDER_Y, _HIP_X, _HIP_Y = 0.18, 1.43, 0.10, 0.95
_UPPER_ARM, _FOREARM, _THIGH, _SHIN = 0.28, 0.25, 0.43, 0.44
TARGET = (0.0, 0.88, 0.0)


@dataclass(frozen=True)
class BodyPose:
    """Limb angles in degrees. Abduction: away from the body in the frontal plane; flexion:
    forward (+Z) swing; elbow/knee: bend (elbow forward, knee backward)."""

    r_arm_abd: float = 10.0
    l_arm_abd: float = 10.0
    r_arm_flex: float = 0.0
    l_arm_flex: float = 0.0
    r_elbow: float = 5.0
    l_elbow: float = 5.0
    r_leg_abd: float = 3.0
    l_leg_abd: float = 3.0
    r_leg_flex: float = 0.0
    l_leg_flex: float = 0.0
    r_knee: float = 0.0
    l_knee: float = 0.0


A_POSE = BodyPose(r_arm_abd=45.0, l_arm_abd=45.0, r_elbow=0.0, l_elbow=0.0, r_leg_abd=6.0, l_leg_abd=6.0)
WALK = BodyPose(r_arm_flex=-25.0, l_arm_flex=25.0, r_elbow=20.0, l_elbow=25.0, r_leg_flex=22.0, l_leg_flex=-15.0, r_knee=10.0, l_knee=25.0)
STAND = BodyPose()
# The sample grid's fixed layouts: name -> (pose, azimuth, elevation).
GRID_VIEWS = {
    "front": (WALK, 15.0, 5.0),
    "side": (STAND, 90.0, 5.0),
    "back": (STAND, 180.0, 5.0),
    "apose": (A_POSE, 0.0, 5.0),
}


def _limb_dir(abd: float, flex: float, side: float) -> np.ndarray:
    """Unit direction of a limb hanging down, abducted toward `side` (+1 left, -1 right) and flexed forward."""
    a, f = math.radians(abd), math.radians(flex)
    d = np.array([side * math.sin(a), -math.cos(a), 0.0])
    return np.array([d[0], d[1] * math.cos(f), -d[1] * math.sin(f)])


def joints_3d(pose: BodyPose, scale: float = 1.0) -> np.ndarray:
    """(18, 3) world positions of the OpenPose-18 joints for `pose`."""
    j = np.zeros((18, 3))
    for i, p in _HEAD.items():
        j[i] = p
    for side, sh, el, wr, hip, kn, an, pre in ((-1, 2, 3, 4, 8, 9, 10, "r"), (1, 5, 6, 7, 11, 12, 13, "l")):
        g = lambda name: getattr(pose, f"{pre}_{name}")  # noqa: E731
        j[sh] = (side * _SHOULDER_X, _SHOULDER_Y, 0.0)
        upper = _limb_dir(g("arm_abd"), g("arm_flex"), side)
        j[el] = j[sh] + _UPPER_ARM * upper
        j[wr] = j[el] + _FOREARM * _limb_dir(g("arm_abd"), g("arm_flex") + g("elbow"), side)
        j[hip] = (side * _HIP_X, _HIP_Y, 0.0)
        j[kn] = j[hip] + _THIGH * _limb_dir(g("leg_abd"), g("leg_flex"), side)
        j[an] = j[kn] + _SHIN * _limb_dir(g("leg_abd"), g("leg_flex") - g("knee"), side)
    return j * scale


def keypoints_2d(pose: BodyPose, camera: Camera, scale: float = 1.0) -> np.ndarray:
    """(18, 3) pixel keypoints (x, y, conf) of `pose` seen by `camera`, with face/ear culling."""
    j = joints_3d(pose, scale)
    pix, depth = camera.project(j)
    to_cam = camera.center.numpy().astype(np.float64) - j[1]
    to_cam /= np.linalg.norm(to_cam)
    conf = np.ones(18)
    facing = to_cam[2]  # the body faces +Z
    if facing < -0.25:  # from behind: no nose
        conf[0] = 0.0
    if facing < -0.1:
        conf[[14, 15]] = 0.0
    elif facing < 0.3 and abs(to_cam[0]) > 0.6:  # profile: the far eye is hidden
        conf[15 if to_cam[0] < 0 else 14] = 0.0
    if to_cam[0] < -0.5:  # camera on the body's right: its left ear is hidden
        conf[17] = 0.0
    if to_cam[0] > 0.5:
        conf[16] = 0.0
    conf[depth <= 0] = 0.0
    inside = (pix[:, 0] >= 0) & (pix[:, 0] < camera.width) & (pix[:, 1] >= 0) & (pix[:, 1] < camera.height)
    conf[~inside] = 0.0
    return np.concatenate([pix, conf[:, None]], axis=1)


def view_label(azimuth: float) -> str:
    az = azimuth % 360.0
    if az <= 45 or az >= 315:
        return "front"
    if 135 <= az <= 225:
        return "back"
    return "side"


def render_view(pose: BodyPose, azimuth: float, elevation: float, size: int, radius: float = 3.0, fov: float = 40.0, scale: float = 1.0) -> np.ndarray:
    cam = Camera.orbit(azimuth, elevation, radius, fov, size, size, target=TARGET)
    return draw_skeleton(keypoints_2d(pose, cam, scale), size, size)


def grid_skeletons(size: int, names: tuple[str, ...]) -> list[tuple[str, np.ndarray]]:
    """The fixed novel-pose layouts of the sample grid (front, side, back, apose)."""
    out = []
    for name in names:
        if name not in GRID_VIEWS:
            raise ValueError(f"unknown grid view {name!r}; known: {sorted(GRID_VIEWS)}")
        pose, az, el = GRID_VIEWS[name]
        out.append((name, render_view(pose, az, el, size)))
    return out


def random_pose(rng: np.random.Generator) -> BodyPose:
    u = rng.uniform
    return BodyPose(
        r_arm_abd=u(0, 80), l_arm_abd=u(0, 80), r_arm_flex=u(-40, 70), l_arm_flex=u(-40, 70),
        r_elbow=u(0, 100), l_elbow=u(0, 100), r_leg_abd=u(0, 20), l_leg_abd=u(0, 20),
        r_leg_flex=u(-25, 35), l_leg_flex=u(-25, 35), r_knee=u(0, 40), l_knee=u(0, 40),
    )


def random_skeletons(n: int, size: int, seed: int) -> list[tuple[np.ndarray, str]]:
    """`n` skeleton maps of random poses from random viewpoints: (uint8 HxWx3, view label)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        pose = random_pose(rng)
        az, el = rng.uniform(0, 360), rng.uniform(-10, 25)
        img = render_view(pose, az, el, size, radius=rng.uniform(2.7, 3.4), scale=rng.uniform(0.9, 1.08))
        out.append((img, view_label(az)))
    return out


def folder_skeletons(folder: Path, size: int) -> list[tuple[np.ndarray, str]]:
    """Skeleton PNGs from a folder (e.g. the body model's rule), resized to `size`; a sidecar
    `<name>.json` with {"view": "front"|"side"|"back"} gives the view phrase of the prompt."""
    files = sorted(Path(folder).glob("*.png"))
    if not files:
        raise InputError(f"{folder}: no skeleton PNGs found (priors.poses)")
    out = []
    for f in files:
        img = cv2.imread(str(f), cv2.IMREAD_COLOR)
        if img is None:
            raise InputError(f"{f}: not a readable image")
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
        if img.shape[:2] != (size, size):
            img = _fit_square(img, size)
        side = f.with_suffix(".json")
        view = json.loads(side.read_text()).get("view", "") if side.exists() else ""
        out.append((img, view))
    return out


def _fit_square(img: np.ndarray, size: int) -> np.ndarray:
    """Letterbox onto a black square (skeleton maps must not be stretched)."""
    h, w = img.shape[:2]
    s = size / max(h, w)
    resized = cv2.resize(img, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_NEAREST)
    canvas = np.zeros((size, size, 3), np.uint8)
    y0, x0 = (size - resized.shape[0]) // 2, (size - resized.shape[1]) // 2
    canvas[y0 : y0 + resized.shape[0], x0 : x0 + resized.shape[1]] = resized
    return canvas
