"""Config of the synthetic OOTD album generator (stage `synth`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Literal

from annotated_types import Ge, Interval

from pfavatar.config import Count, Fraction, NonNegativeInt

SHAPE_PHENOTYPES = ("age", "muscle", "weight", "height", "proportions")  # Anny's, besides gender


@dataclass(frozen=True)
class SynthConfig:
    """One synthetic subject and its album. Every draw follows `seed` (and the album name)."""

    seed: NonNegativeInt = 0  # base seed; the album name is hashed into it so names give different subjects
    n_photos: Count = 16  # album photos
    width: Annotated[int, Ge(32)] = 384  # photo width in pixels
    height: Annotated[int, Ge(32)] = 512  # photo height in pixels
    gt_size: Annotated[int, Ge(32)] = 512  # ground-truth canonical views (0/90/180/270), square
    texture_size: Annotated[int, Ge(16)] = 1024  # baked UV texture size
    supersample: Annotated[int, Interval(ge=1, le=4)] = 2  # antialiasing factor of the renders
    framing: tuple[Fraction, Fraction, Fraction, Fraction] = (0.45, 0.2, 0.2, 0.15)  # P(full body, knees up, upper body, face close-up)
    views: tuple[Fraction, Fraction, Fraction] = (0.65, 0.25, 0.1)  # P(front-ish, side, back) camera azimuth
    walk_probability: Fraction = 0.3  # chance a photo uses the walk cycle instead of a random standing pose
    occluder_probability: Fraction = 0.3  # chance of an object in front of the person
    pose_scale: Fraction = 0.5  # fraction of the joint limits used by random standing poses
    gender: Annotated[float, Interval(ge=-1, le=1)] = -1.0  # Anny phenotype; -1 = random (0 male .. 1 female)
    class_word: str = ""  # "" = "woman"/"man" from the gender (recorded in subject.json)
    shape: dict[str, Fraction] = field(default_factory=dict)  # fixed Anny phenotypes (SHAPE_PHENOTYPES, in [0, 1]); missing = random
    pattern: Literal["", "solid", "stripes", "checks", "dots"] = ""  # pattern of the top and bottom; "" = random

    def __post_init__(self):
        for name in ("framing", "views"):
            probs = getattr(self, name)
            if abs(sum(probs) - 1.0) > 1e-6:
                raise ValueError(f"{name} must be probabilities summing to 1, got {probs}")
        if not (self.gender == -1.0 or 0.0 <= self.gender <= 1.0):
            raise ValueError(f"gender must be -1 (random) or in [0, 1], got {self.gender}")
        for name in self.shape:
            if name not in SHAPE_PHENOTYPES:
                raise ValueError(f"shape.{name}: not one of {list(SHAPE_PHENOTYPES)} (gender has its own option)")
