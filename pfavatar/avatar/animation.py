"""The finished avatar as something to pose: its canonical field, occupancy grid and fitted body.

`load_avatar(avatar/<subject>)` rebuilds them from the render stage's files alone (the body's
shape and canonical pose are in the checkpoint's sidecar); `render_posed` renders one pose
from one camera through `pfavatar.avatar.posed`. Animation, reenactment and the rigged GLB
all start here.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import torch

from pfavatar.avatar.posed import PosedRenderConfig, posed_avatar
from pfavatar.body.config import BodyConfig, body_model
from pfavatar.body.model import Body, CanonicalPose, Pose
from pfavatar.errors import InputError
from pfavatar.nerf.checkpoint import load_field
from pfavatar.nerf.config import RenderConfig
from pfavatar.nerf.render import render


@dataclass
class Avatar:
    field: torch.nn.Module
    occupancy: object
    body: Body


def load_avatar(folder: Path, body_cfg: BodyConfig = BodyConfig()) -> Avatar:
    """avatar/<subject> (or boothavatar/<subject>) -> the avatar; `body_cfg` picks the backend (and SMPL-X files)."""
    folder = Path(folder)
    field, occupancy = load_field(folder / "avatar.safetensors")
    meta = json.loads((folder / "avatar.json").read_text())
    fitted = meta.get("extra", {}).get("body")
    if not fitted:
        raise InputError(f"{folder / 'avatar.json'}: no fitted body in the checkpoint (extra.body)")
    if fitted.get("model", body_cfg.model) != body_cfg.model:
        raise InputError(f"{folder}: the avatar was made with body model {fitted['model']!r}, body.model is {body_cfg.model!r}")
    body = body_model(body_cfg).build(fitted["shape"], CanonicalPose(**fitted["canonical"]))
    field.eval()
    return Avatar(field, occupancy, body)


@torch.no_grad()
def render_posed(avatar: Avatar, pose: Pose, camera, render_cfg: RenderConfig, posed_cfg: PosedRenderConfig,
                 bg=(1.0, 1.0, 1.0)) -> dict:
    """rgb (H, W, 3) over `bg` and opacity (H, W), numpy, of the avatar in `pose` seen by `camera`."""
    field, occ = posed_avatar(avatar.field, avatar.occupancy, avatar.body, pose, posed_cfg)
    out = render(field, occ, camera, bg_color=torch.tensor(bg, dtype=torch.float32), cfg=render_cfg)
    return {"rgb": out["rgb"].clamp(0, 1).numpy(), "opacity": out["opacity"].clamp(0, 1).numpy()}
