"""Config of the synthetic OOTD album generator (stage `synth`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

SHAPE_PHENOTYPES = ("age", "muscle", "weight", "height", "proportions")  # Anny's, besides gender


@dataclass(frozen=True)
class SynthConfig:
    """One synthetic subject and its album. Every draw follows `seed` (and the album name)."""

    seed: int = 0  # base seed; the album name is hashed into it so names give different subjects
    n_photos: int = 16  # album photos
    width: int = 384  # photo width in pixels
    height: int = 512  # photo height in pixels
    gt_size: int = 512  # ground-truth canonical views (0/90/180/270), square
    texture_size: int = 1024  # baked UV texture size
    supersample: int = 2  # antialiasing factor of the renders
    framing: tuple[float, float, float, float] = (0.45, 0.2, 0.2, 0.15)  # P(full body, knees up, upper body, face close-up)
    views: tuple[float, float, float] = (0.65, 0.25, 0.1)  # P(front-ish, side, back) camera azimuth
    walk_probability: float = 0.3  # chance a photo uses the walk cycle instead of a random standing pose
    occluder_probability: float = 0.3  # chance of an object in front of the person
    pose_scale: float = 0.5  # fraction of the joint limits used by random standing poses
    gender: float = -1.0  # Anny phenotype; -1 = random (0 male .. 1 female)
    class_word: str = ""  # "" = "woman"/"man" from the gender (recorded in subject.json)
    shape: dict[str, float] = field(default_factory=dict)  # fixed Anny phenotypes (SHAPE_PHENOTYPES, in [0, 1]); missing = random
    pattern: Literal["", "solid", "stripes", "checks", "dots"] = ""  # pattern of the top and bottom; "" = random

    def __post_init__(self):
        if self.n_photos < 1 or self.width < 32 or self.height < 32 or self.gt_size < 32:
            raise ValueError("n_photos must be >= 1 and image sizes >= 32")
        for name in ("framing", "views"):
            probs = getattr(self, name)
            if min(probs) < 0 or abs(sum(probs) - 1.0) > 1e-6:
                raise ValueError(f"{name} must be probabilities summing to 1, got {probs}")
        if not (self.gender == -1.0 or 0.0 <= self.gender <= 1.0):
            raise ValueError(f"gender must be -1 (random) or in [0, 1], got {self.gender}")
        for name, value in self.shape.items():
            if name not in SHAPE_PHENOTYPES:
                raise ValueError(f"shape.{name}: not one of {list(SHAPE_PHENOTYPES)} (gender has its own option)")
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"shape.{name} must be in [0, 1], got {value}")
        if self.supersample not in (1, 2, 3, 4):
            raise ValueError(f"supersample must be 1..4, got {self.supersample}")
