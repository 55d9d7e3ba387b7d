"""The camera sampler distillation uses: orbit cameras around the canonical body, part zoom-ins
(face, hands, feet) centred on the part's keypoints, ranges that widen over training, and a
view label (front / side / back / overhead) for view-dependent prompts.

Deterministic: every draw comes from the `np.random.Generator` or `torch.Generator` passed in.
Azimuth follows `pfavatar.body.world` (0 = in front of the body, 90 = on its left side).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

import numpy as np
import torch
from annotated_types import Ge, Interval

from pfavatar.body.camera import Camera
from pfavatar.body.model import Body
from pfavatar.config import Elevation, FieldOfView, Fraction, NonNegative, Positive

Range = tuple[float, float]
Azimuth = Annotated[float, Interval(ge=-360, le=360)]  # degrees, 0 = front of the body


@dataclass(frozen=True)
class PartZoom:
    """A zoom-in on one body part: how often, and how close."""

    probability: Fraction = 0.0  # chance a sample is this zoom-in
    radius: tuple[Positive, Positive] = (0.4, 0.7)  # camera distance from the part centre (m)
    elevation_deg: tuple[Elevation, Elevation] = (-10.0, 30.0)  # elevation range for this part
    fov_deg: tuple[FieldOfView, FieldOfView] = (30.0, 40.0)  # vertical field of view


@dataclass(frozen=True)
class CameraSamplerConfig:
    """Orbit ranges at the end of training (`*_start`: at progress 0; they widen linearly
    until progress `widen_until`). Zoom-in probabilities are per sample."""

    width: Annotated[int, Ge(8)] = 512  # image width in pixels
    height: Annotated[int, Ge(8)] = 512  # image height in pixels
    azimuth_deg: tuple[Azimuth, Azimuth] = (-180.0, 180.0)  # full azimuth range (0 = front of the body)
    azimuth_start_deg: tuple[Azimuth, Azimuth] = (-180.0, 180.0)  # azimuth range at progress 0
    elevation_deg: tuple[Elevation, Elevation] = (-10.0, 45.0)  # full elevation range (positive = above)
    elevation_start_deg: tuple[Elevation, Elevation] = (0.0, 20.0)  # elevation range at progress 0
    radius: tuple[Positive, Positive] = (2.6, 3.4)  # camera distance from the body centre (m)
    radius_start: tuple[Positive, Positive] = (2.9, 3.2)  # distance range at progress 0
    fov_deg: tuple[FieldOfView, FieldOfView] = (38.0, 45.0)  # vertical field of view range
    target_jitter: NonNegative = 0.05  # uniform jitter of the look-at target (m, per axis)
    widen_until: Annotated[float, Interval(gt=0, le=1)] = 0.5  # training progress at which the full ranges are reached
    overhead_deg: Annotated[float, Interval(ge=0, le=90)] = 60.0  # elevation above which the view label is "overhead"
    face: PartZoom = field(default_factory=lambda: PartZoom(0.15, (0.45, 0.7), (-10.0, 25.0), (30.0, 40.0)))
    hands: PartZoom = field(default_factory=lambda: PartZoom(0.05, (0.35, 0.6), (-20.0, 40.0), (30.0, 40.0)))
    feet: PartZoom = field(default_factory=lambda: PartZoom(0.03, (0.6, 0.9), (0.0, 40.0), (30.0, 40.0)))

    def __post_init__(self):
        total = self.face.probability + self.hands.probability + self.feet.probability
        if total > 1.0:
            raise ValueError(f"zoom-in probabilities must sum to <= 1, got {total}")


@dataclass
class CameraSample:
    camera: Camera
    azimuth_deg: float
    elevation_deg: float
    radius: float
    fov_deg: float
    target: tuple[float, float, float]
    part: str  # "body", "face", "left_hand", "right_hand", "left_foot", "right_foot"
    view: str  # "front", "side", "back" or "overhead"


def view_label(azimuth_deg: float, elevation_deg: float = 0.0, overhead_deg: float = 60.0) -> str:
    """front for |azimuth| < 45, side up to 135, back beyond; overhead above `overhead_deg`."""
    if elevation_deg >= overhead_deg:
        return "overhead"
    a = abs((azimuth_deg + 180.0) % 360.0 - 180.0)
    return "front" if a < 45.0 else "side" if a < 135.0 else "back"


def widen(start: Range, full: Range, progress: float, until: float) -> Range:
    """The range at training `progress` in [0, 1]: `start` at 0, `full` from `until` on."""
    t = min(1.0, max(0.0, progress) / until)
    return (start[0] + t * (full[0] - start[0]), start[1] + t * (full[1] - start[1]))


def _uniform(gen, lo: float, hi: float) -> float:
    if isinstance(gen, torch.Generator):
        u = float(torch.rand((), generator=gen))
    else:
        u = float(gen.random())
    return lo + (hi - lo) * u


class CameraSampler:
    """Samples cameras around a canonical `Body` (its keypoints give the zoom-in centres)."""

    def __init__(self, body: Body, config: CameraSamplerConfig = CameraSamplerConfig()):
        self.config = config
        kp, hands = body.keypoints()
        kp = kp.numpy().astype(np.float64)
        height = float(body.vertices[:, 1].max())
        self.centres = {
            "body": np.array([0.0, 0.5 * height, 0.0]),
            "face": kp[[0, 14, 15, 16, 17]].mean(0),
            "left_hand": (hands[0].numpy().mean(0) if hands is not None else kp[7]).astype(np.float64),
            "right_hand": (hands[1].numpy().mean(0) if hands is not None else kp[4]).astype(np.float64),
            "left_foot": kp[13] + np.array([0.0, -0.03, 0.05]),
            "right_foot": kp[10] + np.array([0.0, -0.03, 0.05]),
        }

    def pick_part(self, gen) -> str:
        c = self.config
        u = _uniform(gen, 0.0, 1.0)
        side = "left" if _uniform(gen, 0.0, 1.0) < 0.5 else "right"
        if u < c.face.probability:
            return "face"
        if u < c.face.probability + c.hands.probability:
            return f"{side}_hand"
        if u < c.face.probability + c.hands.probability + c.feet.probability:
            return f"{side}_foot"
        return "body"

    def sample(self, gen, progress: float = 1.0, part: str | None = None) -> CameraSample:
        """One camera. `part` forces a zoom-in ("face", "left_hand", ...) or "body"."""
        c = self.config
        part = part or self.pick_part(gen)
        az = _uniform(gen, *widen(c.azimuth_start_deg, c.azimuth_deg, progress, c.widen_until))
        if part == "body":
            el = _uniform(gen, *widen(c.elevation_start_deg, c.elevation_deg, progress, c.widen_until))
            radius = _uniform(gen, *widen(c.radius_start, c.radius, progress, c.widen_until))
            fov = _uniform(gen, *c.fov_deg)
            jitter = c.target_jitter
        else:
            zoom = {"face": c.face, "left_hand": c.hands, "right_hand": c.hands, "left_foot": c.feet, "right_foot": c.feet}[part]
            el = _uniform(gen, *zoom.elevation_deg)
            radius = _uniform(gen, *zoom.radius)
            fov = _uniform(gen, *zoom.fov_deg)
            jitter = 0.2 * c.target_jitter
        target = self.centres[part] + np.array([_uniform(gen, -jitter, jitter) for _ in range(3)])
        cam = Camera.orbit(az, el, radius, fov, c.width, c.height, target=target)
        return CameraSample(cam, az, el, radius, fov, tuple(float(v) for v in target), part, view_label(az, el, c.overhead_deg))
