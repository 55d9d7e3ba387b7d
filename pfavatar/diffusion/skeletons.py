"""The skeleton maps ControlBooth conditions on, all of them skeletons of the body model.

- CPPL priors read a folder of skeleton PNGs (`folder_skeletons`): by default the body
  model's `prior_poses` rule output (random plausible poses from random viewpoints,
  `pfavatar.body.prior_poses`), or a user's own folder.
- The sample grid's fixed views (`grid_skeletons`: front, side, back, A-pose) are the
  canonical body (`pfavatar.body.config.build_body`) in a walk pose or its A-pose, seen by
  `Camera.orbit` cameras and drawn by `pfavatar.body.skeleton.skeleton_map` (projection,
  self-occlusion culling and THE drawing function `pfavatar.pose.openpose.draw_skeleton`).

The body is built once per process (Anny: a few seconds from its cache).
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from pfavatar.body.camera import Camera
from pfavatar.body.config import BodyConfig, build_body
from pfavatar.body.model import Body, PosedBody
from pfavatar.body.poses import walk_pose
from pfavatar.body.skeleton import skeleton_map
from pfavatar.config import config_hash, to_dict
from pfavatar.errors import InputError

# The sample grid's fixed layouts: name -> (walk phase, or None for the canonical A-pose,
# azimuth, elevation in degrees; azimuth 0 = in front of the body, 90 = on its left).
GRID_VIEWS = {
    "front": (0.25, 15.0, 5.0),
    "side": (0.25, 90.0, 5.0),
    "back": (0.75, 180.0, 5.0),
    "apose": (None, 0.0, 5.0),
}
GRID_RADIUS_M, GRID_FOV_DEG = 3.0, 40.0

_BODIES: dict[str, Body] = {}


def body_for(cfg: BodyConfig = BodyConfig()) -> Body:
    """The canonical body of `cfg`, built once per process."""
    key = config_hash(to_dict(cfg))
    if key not in _BODIES:
        _BODIES[key] = build_body(cfg)
    return _BODIES[key]


def grid_view(body: Body, name: str, size: int) -> tuple[Camera, PosedBody | None]:
    """(camera, posed body or None = canonical) of grid view `name`, aimed at the body's middle."""
    if name not in GRID_VIEWS:
        raise ValueError(f"unknown grid view {name!r}; known: {sorted(GRID_VIEWS)}")
    phase, az, el = GRID_VIEWS[name]
    target = (0.0, 0.5 * float(body.vertices[:, 1].max()), 0.0)
    camera = Camera.orbit(az, el, GRID_RADIUS_M, GRID_FOV_DEG, size, size, target=target)
    posed = None if phase is None else body.pose(walk_pose(body, phase))
    return camera, posed


def grid_skeletons(size: int, names: tuple[str, ...], body_cfg: BodyConfig = BodyConfig()) -> list[tuple[str, np.ndarray]]:
    """The fixed novel-pose layouts of the sample grid: (name, skeleton map (size, size, 3) uint8)."""
    body = body_for(body_cfg)
    out = []
    for name in names:
        camera, posed = grid_view(body, name, size)
        out.append((name, skeleton_map(body, camera, posed)[0]))
    return out


def folder_skeletons(folder: Path, size: int) -> list[tuple[np.ndarray, str]]:
    """Skeleton PNGs from a folder (the body model's `prior_poses/...` or a user's), resized to
    `size`; a sidecar `<name>.json` with {"view": "front"|"side"|"back"} gives the prompt's view phrase."""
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
        try:
            view = json.loads(side.read_text()).get("view", "") if side.exists() else ""
        except ValueError as exc:
            raise InputError(f"{side}: not a readable JSON sidecar ({exc})") from None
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
