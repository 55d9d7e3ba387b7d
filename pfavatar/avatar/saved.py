"""A saved avatar read back: the NeRF of boothavatar/<subject> (or avatar/<subject>) and the fitted
canonical body it lives in, with the checks every reader needs (render, try-on, evaluation,
animation, reenactment): the checkpoint records a body, made with the configured body model."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import torch

from pfavatar.body.config import BodyConfig, body_model
from pfavatar.body.model import Body, CanonicalPose
from pfavatar.errors import InputError
from pfavatar.nerf.checkpoint import load_field


@dataclass
class Avatar:
    field: torch.nn.Module
    occupancy: object
    body: Body


def avatar_body(avatar_json: Path, body_cfg: BodyConfig = BodyConfig()) -> Body:
    """The avatar's canonical body (shape and canonical pose recorded in avatar.json), built with
    `body_cfg`'s backend; a missing body or another body model is an error naming the file."""
    avatar_json = Path(avatar_json)
    try:
        fitted = json.loads(avatar_json.read_text()).get("extra", {}).get("body")
    except (OSError, ValueError) as exc:
        raise InputError(f"{avatar_json}: cannot read the avatar's metadata ({exc})") from None
    if not fitted:
        raise InputError(f"{avatar_json}: no fitted body in the checkpoint (extra.body)")
    if fitted.get("model", body_cfg.model) != body_cfg.model:
        raise InputError(f"{avatar_json.parent}: the avatar was made with body model {fitted['model']!r}, body.model is {body_cfg.model!r}")
    return body_model(body_cfg).build(fitted["shape"], CanonicalPose(**fitted["canonical"]))


def load_avatar(folder: Path, body_cfg: BodyConfig = BodyConfig(), device: torch.device | str = "cpu") -> Avatar:
    """avatar/<subject> (or boothavatar/<subject>) -> the avatar, its NeRF on `device` in eval mode;
    `body_cfg` picks the body backend (and SMPL-X files)."""
    folder = Path(folder)
    body = avatar_body(folder / "avatar.json", body_cfg)
    field, occupancy = load_field(folder / "avatar.safetensors", device)
    field.eval()
    return Avatar(field, occupancy, body)
