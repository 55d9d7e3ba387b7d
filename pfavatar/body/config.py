"""Config of the body model (stage `body`) and the factory every stage builds its body with."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

from annotated_types import Interval

from pfavatar.body.model import Body, BodyModel, CanonicalPose
from pfavatar.config import Elevation, FieldOfView, Positive


@dataclass(frozen=True)
class BodyConfig:
    """Which body model, its shape, the canonical A-pose, and the random prior poses (CPPL)."""

    model: Literal["anny", "smplx"] = "anny"  # body model backend: anny (ships with pip) or smplx (the user's licensed files)
    shape: dict[str, Annotated[float, Interval(ge=-10, le=10)]] = field(default_factory=dict)  # Anny phenotypes in [0, 1] (missing = 0.5) or SMPL-X betas beta0.. (missing = 0)
    smplx_path: str = ""  # SMPL-X: model file or folder (SMPLX_<GENDER>.npz/.pkl, or in smplx/), relative to the repo root or absolute
    smplx_gender: Literal["neutral", "male", "female"] = "neutral"  # SMPL-X: which model file of the folder
    smplx_num_betas: Annotated[int, Interval(ge=1, le=300)] = 10  # SMPL-X: shape coefficients (betas) used
    arm_angle_deg: Annotated[float, Interval(ge=0, le=90)] = 45.0  # canonical A-pose: arms this far below horizontal
    leg_angle_deg: Annotated[float, Interval(ge=0, le=30)] = 5.0  # canonical A-pose: each leg this far from vertical
    prior_pose_scale: Annotated[float, Interval(gt=0, le=1)] = 0.8  # random prior poses use this fraction of the joint limits
    prior_elevation_deg: tuple[Elevation, Elevation] = (-5.0, 30.0)  # camera elevation range of prior skeletons
    prior_radius: tuple[Positive, Positive] = (2.4, 3.2)  # camera distance range of prior skeletons (m)
    prior_fov_deg: tuple[FieldOfView, FieldOfView] = (35.0, 45.0)  # vertical field of view range of prior skeletons

    @property
    def canonical(self) -> CanonicalPose:
        return CanonicalPose(self.arm_angle_deg, self.leg_angle_deg)


def body_model(cfg: BodyConfig) -> BodyModel:
    """The configured backend; a missing or unreadable SMPL-X file is a ConfigError naming body.smplx_path."""
    if cfg.model == "smplx":
        from pfavatar.body.cache import REPO_ROOT
        from pfavatar.body.smplx_model import SMPLXModel

        path = REPO_ROOT / Path(cfg.smplx_path).expanduser() if cfg.smplx_path else ""  # an absolute path stays as is
        return SMPLXModel(path, cfg.smplx_gender, cfg.smplx_num_betas)
    from pfavatar.body.anny_model import AnnyModel

    return AnnyModel()


def build_body(cfg: BodyConfig = BodyConfig()) -> Body:
    """The canonical body a stage works in (shape and A-pose from the config)."""
    try:
        return body_model(cfg).build(dict(cfg.shape), cfg.canonical)
    except ValueError as exc:
        from pfavatar.errors import ConfigError

        raise ConfigError(f"body: {exc}") from None
