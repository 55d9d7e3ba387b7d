"""OOTD photo staging: framing, camera placement, cluttered backgrounds, occluders, lighting."""

from __future__ import annotations

import math

import cv2
import numpy as np

from pfavatar.body.camera import Camera, look_at
from pfavatar.body.raster import Light

FRAMINGS = ("full", "knees_up", "upper_body", "face")


def place_camera(rng: np.random.Generator, keypoints: np.ndarray, top_y: float, framing: str, azimuth: float,
                 width: int, height: int) -> tuple[Camera, dict]:
    """A phone-like camera (vertical FOV 40-60 deg, held 1.0-1.7 m high) framing a region of the
    posed body given its world OpenPose keypoints (18, 3) and the top of its head."""
    nose_y = keypoints[0, 1]
    lo = {"full": -0.04, "knees_up": keypoints[[9, 12], 1].mean() - 0.05,
          "upper_body": keypoints[[8, 11], 1].mean() + 0.05, "face": nose_y - 0.16}[framing]
    hi = top_y + (0.05 if framing != "face" else 0.03)
    centre_xz = keypoints[[1, 8, 11], :].mean(0) if framing != "face" else keypoints[0]
    fov = float(rng.uniform(40.0, 60.0))
    fill = float(rng.uniform(0.8, 0.95)) if framing != "face" else float(rng.uniform(0.7, 0.9))
    extent = (hi - lo) / fill
    dist = extent / (2 * math.tan(math.radians(fov) / 2))
    cam_h = float(rng.uniform(1.0, 1.7)) if framing != "face" else float(nose_y + rng.uniform(-0.1, 0.15))
    target = np.array([centre_xz[0], 0.5 * (lo + hi), centre_xz[2]])
    target[:2] += rng.uniform(-0.03, 0.03, 2) * extent
    az = math.radians(azimuth)
    horiz = math.sqrt(max(dist**2 - (cam_h - target[1]) ** 2, (0.3 * dist) ** 2))
    eye = target + np.array([horiz * math.sin(az), 0.0, horiz * math.cos(az)])
    eye[1] = cam_h
    roll = math.radians(rng.uniform(-4, 4))
    up = (math.sin(roll) * math.cos(az), math.cos(roll), -math.sin(roll) * math.sin(az))
    cam = Camera.from_fov(fov, width, height, look_at(eye, target, up))
    return cam, {"framing": framing, "fov_deg": fov, "azimuth_deg": azimuth, "camera_height": cam_h,
                 "distance": float(np.linalg.norm(eye - target))}


def background(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """A cluttered room-like background (H, W, 3) float32: wall and floor, furniture blocks,
    shelves, posters, a window, and noise, slightly blurred as by a phone's depth of field."""
    wall = rng.uniform(0.3, 0.9, 3)
    floor = rng.uniform(0.15, 0.6, 3)
    horizon = int(height * rng.uniform(0.55, 0.8))
    img = np.empty((height, width, 3), np.float32)
    ramp = np.linspace(0.9, 1.1, height)[:, None, None]
    img[:] = wall * ramp
    img[horizon:] = floor * np.linspace(0.8, 1.1, height - horizon)[:, None, None]
    for _ in range(int(rng.integers(4, 10))):
        x0, y0 = int(rng.integers(0, width)), int(rng.integers(0, height))
        w, h = int(rng.integers(width // 12, width // 2)), int(rng.integers(height // 12, height // 2))
        colour = tuple(float(c) for c in rng.uniform(0.05, 0.95, 3))
        kind = rng.integers(0, 3)
        if kind == 0:
            cv2.rectangle(img, (x0, y0), (x0 + w, y0 + h), colour, -1)
        elif kind == 1:
            cv2.ellipse(img, (x0, y0), (w // 2, h // 3), float(rng.uniform(0, 180)), 0, 360, colour, -1)
        else:
            for k in range(int(rng.integers(2, 5))):
                yy = y0 + k * max(4, h // 4)
                cv2.line(img, (x0, yy), (x0 + w, yy), colour, int(rng.integers(2, 6)))
    noise = rng.standard_normal((height // 8 + 1, width // 8 + 1, 3)).astype(np.float32) * 0.05
    img += cv2.resize(noise, (width, height), interpolation=cv2.INTER_CUBIC)
    k = int(rng.integers(1, 4)) * 2 + 1
    return np.clip(cv2.GaussianBlur(img, (k, k), 0), 0, 1)


def occluder(rng: np.random.Generator, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """An object in front of the person (a bag, a chair back, a plant pot...): (mask (H, W) bool,
    colour image (H, W, 3)), placed over part of the silhouette; None if the person is not in frame."""
    ys, xs = np.nonzero(alpha > 0.5)
    if len(ys) == 0:
        return None
    H, W = alpha.shape
    y_lo, y_hi, x_lo, x_hi = ys.min(), ys.max(), xs.min(), xs.max()
    bw, bh = max(8, x_hi - x_lo), max(8, y_hi - y_lo)
    mask = np.zeros((H, W), np.uint8)
    cx = int(rng.uniform(x_lo - 0.1 * bw, x_hi + 0.1 * bw))
    cy = int(rng.uniform(y_lo + 0.5 * bh, y_hi + 0.1 * bh))
    w, h = int(rng.uniform(0.2, 0.45) * bw), int(rng.uniform(0.12, 0.3) * bh)
    if rng.random() < 0.5:
        cv2.rectangle(mask, (cx - w // 2, cy - h // 2), (cx + w // 2, cy + h // 2), 1, -1)
    else:
        cv2.ellipse(mask, (cx, cy), (max(2, w // 2), max(2, h // 2)), float(rng.uniform(0, 180)), 0, 360, 1, -1)
    colour = rng.uniform(0.05, 0.9, 3).astype(np.float32)
    shade = np.linspace(1.1, 0.8, H, dtype=np.float32)[:, None, None]
    return mask.astype(bool), np.clip(np.broadcast_to(colour, (H, W, 3)) * shade, 0, 1)


def light(rng: np.random.Generator, camera: Camera) -> tuple[Light, dict]:
    """Key light from roughly the camera's side and above, random warmth, ambient and strength."""
    c2w = camera.c2w.numpy()
    toward_cam = -c2w[:3, 2]
    side = c2w[:3, 0] * rng.uniform(-1.0, 1.0)
    direction = toward_cam + side + np.array([0.0, rng.uniform(0.2, 1.0), 0.0])
    warmth = rng.uniform(-0.08, 0.08)
    color = (1.0 + warmth, 1.0, 1.0 - warmth)
    lt = Light(tuple(float(v) for v in direction), tuple(float(v) for v in color),
               ambient=float(rng.uniform(0.35, 0.6)), diffuse=float(rng.uniform(0.45, 0.8)))
    return lt, {"direction": list(lt.direction), "color": list(lt.color), "ambient": lt.ambient, "diffuse": lt.diffuse}
