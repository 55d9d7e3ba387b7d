"""Text-guided try-on: continue distilling a finished avatar with an edit prompt, inside one outfit region.

The region (upper body, lower body, shoes, hair: `pfavatar.body.outfit_regions`) is carried into
canonical space by each point's nearest body vertex, within `region.max_distance` of the body,
and baked into a boolean cell grid over the field's box (the occupancy grid's lookup). A view's
pixels are in the region's projection when their visible surface is. SDS renders
a composite field: the trainable copy at sample points inside the region, the frozen original
everywhere else, so the edit prompt's gradient reaches only the region. The trainable copy still
shares its hash tables and MLPs across the region's border, so a preservation loss holds its
outputs (pre-activation density and colour) to the original's at points outside the region,
drawn around the body and in the whole box. The result is an ordinary avatar field.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Annotated, Callable

import numpy as np
import torch
from annotated_types import Interval
from scipy.spatial import cKDTree
from torch import nn

from pfavatar.avatar.schedules import Schedulable, ScheduleConfig, value_at
from pfavatar.avatar.trainer import BoothAvatar, BoothAvatarConfig, PromptConfig, TrainConfig, WeightsConfig
from pfavatar.body.outfit_regions import OutfitRegion, outfit_mask
from pfavatar.config import Count, Fraction, NonNegative, NonNegativeInt
from pfavatar.names import SAFE_NAME
from pfavatar.nerf.config import NerfConfig, OccupancyConfig
from pfavatar.nerf.field import AvatarField
from pfavatar.nerf.occupancy import OccupancyGrid



@dataclass(frozen=True)
class EditConfig:
    """One edit: what to wear, and where."""

    prompt: str = ""  # the edit's words, put into `prompt_template` as {edit}, e.g. "wearing a red leather jacket"
    region: OutfitRegion = "upper_body"  # the outfit region the edit may change

    def __post_init__(self):
        if not self.prompt.strip():
            raise ValueError("prompt must not be empty")


@dataclass(frozen=True)
class RegionConfig:
    """How the outfit region is carried from the body surface into canonical space."""

    max_distance: Annotated[float, Interval(gt=0.0, le=0.5)] = 0.12  # points farther than this from the body surface belong to no region (m): the edit's room to grow
    grid_resolution: Annotated[int, Interval(ge=8, le=512)] = 128  # cells of the region lookup grid along the longest side of the field's box


@dataclass(frozen=True)
class PreserveConfig:
    """Points outside the region where the edited field is held to the original."""

    num_points: Count = 40000  # points drawn once per run
    batch: Count = 4096  # points per step
    surface_jitter: NonNegative = 0.03  # std of the points' offsets from body-surface samples (m)
    uniform_fraction: Fraction = 0.2  # share of the points drawn uniformly in the field's box instead
    seed: NonNegativeInt = 0  # seed of the draw


@dataclass(frozen=True)
class TryOnWeights:
    """Loss weights, each schedulable over the edit's steps."""

    sds: Schedulable[NonNegative] = 1.0  # SDS with the edit prompt (inside the region)
    geo: Schedulable[NonNegative] = 1.0  # multiplies boothavatar.geo.weight (hands and face stay on their part meshes)
    preserve: Schedulable[NonNegative] = 10.0  # outside the region: squared difference to the original's density logit and colour


DEFAULT_EDITS = {
    "red_jacket": EditConfig("wearing a red leather jacket", "upper_body"),
    "jeans": EditConfig("wearing blue denim jeans", "lower_body"),
    "sneakers": EditConfig("wearing white sneakers", "shoes"),
    "blonde": EditConfig("with long blonde hair", "hair"),
}


@dataclass(frozen=True)
class TryOnConfig:
    """Try-on edits of a finished avatar; SDS, camera, geo and prompt negatives come from `boothavatar`."""

    edits: dict[str, EditConfig] = field(default_factory=lambda: dict(DEFAULT_EDITS))  # edit name (the tryon/<subject>/<edit> folder) -> its prompt and region
    prompt_template: str = "a photo of {token} {class_word} {edit}, {view} view, {part}"  # the SDS prompt; {edit} = the edit's prompt
    train: TrainConfig = field(default_factory=lambda: TrainConfig(
        steps=600, lr=0.005, resolution=ScheduleConfig("step", ((0.0, 128.0), (0.5, 256.0), (0.75, 512.0))),
        checkpoint_every=200))  # the edit's own schedule: lower rate than from scratch (the avatar is converged)
    weights: TryOnWeights = field(default_factory=TryOnWeights)
    region: RegionConfig = field(default_factory=RegionConfig)
    preserve: PreserveConfig = field(default_factory=PreserveConfig)

    def __post_init__(self):
        for name in self.edits:
            if not SAFE_NAME.match(name):
                raise ValueError(f"edit name {name!r} is not a safe identifier (it names the tryon/<subject>/<edit> folder)")
        if "{edit}" not in self.prompt_template:
            raise ValueError(f"prompt_template must contain {{edit}}, got {self.prompt_template!r}")


def edit_run_config(booth: BoothAvatarConfig, cfg: TryOnConfig, edit: EditConfig) -> BoothAvatarConfig:
    """The BoothAvatar settings of an edit run: the avatar's SDS, cameras and L_geo; the edit's
    schedule, weights and prompt; no album term (the album shows the outfit being replaced)."""
    words = edit.prompt.replace("{", "{{").replace("}", "}}")
    template = cfg.prompt_template.replace("{edit}", words)
    return BoothAvatarConfig(
        train=cfg.train, sds=booth.sds, geo=booth.geo, album=booth.album, camera=booth.camera,
        weights=WeightsConfig(sds=cfg.weights.sds, geo=cfg.weights.geo, album=0.0),
        prompt=PromptConfig(template=template, negative=booth.prompt.negative), personalized=booth.personalized,
    )


def region_grid(body, region: str, field: AvatarField, cfg: RegionConfig) -> OccupancyGrid:
    """Boolean cells over the field's box: in the region when the cell centre's nearest body
    vertex is in it and lies within `max_distance`."""
    grid = OccupancyGrid(OccupancyConfig(resolution=cfg.grid_resolution, dilation=0), field=field)
    shape = grid.shape
    axes = [(torch.arange(n) + 0.5) for n in shape]
    ijk = torch.stack(torch.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    centres = grid.bbox_min + ijk * grid.cell_size
    dist, nearest = cKDTree(body.vertices.numpy()).query(centres.numpy(), distance_upper_bound=cfg.max_distance)
    found = np.isfinite(dist)
    inside = np.zeros(len(centres), dtype=bool)
    inside[found] = outfit_mask(body, region).numpy()[nearest[found]]
    grid.occupied = torch.as_tensor(inside).reshape(shape)
    return grid


def _scatter(inside: torch.Tensor, a: tuple[torch.Tensor, ...], b: tuple[torch.Tensor, ...]) -> tuple[torch.Tensor, ...]:
    """Merge per-point outputs: `a` at the points where `inside`, `b` at the others."""
    out = []
    for va, vb in zip(a, b):
        merged = va.new_zeros((len(inside), *va.shape[1:]))
        merged[inside] = va
        merged[~inside] = vb.to(va.dtype)
        out.append(merged)
    return tuple(out)


class RegionEditField(nn.Module):
    """The trainable field inside the region, the frozen original outside it (the renderer's field protocol)."""

    def __init__(self, field: AvatarField, original: AvatarField, region: OccupancyGrid):
        super().__init__()
        self.field, self.original, self.region = field, original, region
        self.bbox_min, self.bbox_max = field.bbox_min, field.bbox_max

    def _query(self, x: torch.Tensor, fn: Callable) -> tuple[torch.Tensor, ...]:
        inside = self.region.occupied_at(x)
        edited = fn(self.field, x[inside])
        with torch.no_grad():
            kept = fn(self.original, x[~inside])
        return _scatter(inside, edited, kept)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self._query(x, lambda f, p: f(p))

    def density(self, x: torch.Tensor) -> torch.Tensor:
        return self._query(x, lambda f, p: (f.density(p),))[0]


def preservation_points(body, field: AvatarField, region: OccupancyGrid, cfg: PreserveConfig) -> torch.Tensor:
    """Points outside the region: body-surface samples jittered by `surface_jitter`, plus a
    `uniform_fraction` drawn in the whole box (the original's empty space stays empty)."""
    import trimesh

    rng = np.random.default_rng(cfg.seed)
    n_uniform = int(round(cfg.uniform_fraction * cfg.num_points))
    mesh = trimesh.Trimesh(body.vertices.numpy().astype(np.float64), body.faces.numpy(), process=False)
    surface, _ = trimesh.sample.sample_surface(mesh, 2 * (cfg.num_points - n_uniform), seed=cfg.seed)
    near = surface + rng.normal(0.0, cfg.surface_jitter, surface.shape)
    lo, hi = (np.asarray(b) for b in field.host_bbox)
    uniform = lo + rng.random((2 * n_uniform, 3)) * (hi - lo)
    picked = []
    for pts, n in ((near, cfg.num_points - n_uniform), (uniform, n_uniform)):
        pts = torch.as_tensor(pts, dtype=torch.float32)
        picked.append(pts[~region.occupied_at(pts)][:n])
    return torch.cat(picked)


def preservation_loss(edited: AvatarField, original: AvatarField, points: torch.Tensor) -> torch.Tensor:
    """Mean squared difference of density logits (the shared mesh prior cancels) plus of colours."""
    with torch.no_grad():
        logit0, rgb0 = original.density_residual(points), original(points)[1]
    return (edited.density_residual(points) - logit0).square().mean() + (edited(points)[1] - rgb0).square().mean()


class TryOn(BoothAvatar):
    """BoothAvatar's loop on a copy of a finished avatar, restricted to one region, plus the preservation term."""

    def __init__(self, cfg: TryOnConfig, edit: EditConfig, booth: BoothAvatarConfig, nerf_cfg: NerfConfig, body,
                 start: tuple[AvatarField, OccupancyGrid], guidance=None, class_word: str = "person", token: str = "sks",
                 device: torch.device | str | None = None):
        field_, occupancy = start
        self.original = copy.deepcopy(field_).requires_grad_(False)
        super().__init__(edit_run_config(booth, cfg, edit), nerf_cfg, body, guidance=guidance, class_word=class_word,
                         token=token, start=(field_, occupancy), device=device)
        self.tryon, self.edit = cfg, edit
        self.original.to(self.device)
        region = region_grid(body, edit.region, field_, cfg.region)  # built on the host, then moved
        self.preserve_points = preservation_points(body, field_, region, cfg.preserve).to(self.device)
        self.region = region.to(self.device)
        self.sds_field = RegionEditField(self.field, self.original, self.region)

    def losses(self, step: int, total: int) -> tuple[torch.Tensor, dict]:
        loss, row = super().losses(step, total)
        w = value_at(self.tryon.weights.preserve, step, total)
        if w > 0:
            idx = torch.randint(0, len(self.preserve_points), (min(self.tryon.preserve.batch, len(self.preserve_points)),),
                                generator=self.gen)
            term = preservation_loss(self.field, self.original, self.preserve_points[idx])
            loss = loss + w * term
            row["preserve"] = term.detach()
        return loss, row


def region_projection(view: dict, camera, region: OccupancyGrid) -> np.ndarray:
    """(H, W) bool: the pixels of a `render_cameras` view whose visible surface (at the expected
    depth along the ray) lies in the region."""
    origins, dirs = camera.rays()
    points = origins + dirs * torch.from_numpy(view["depth"])[..., None]
    return (region.occupied_at(points.to(region.bbox_min.device)).cpu() & torch.from_numpy(view["alpha"] > 0.5)).numpy()


def region_change(original: list[np.ndarray], edited: list[np.ndarray], masks: list[np.ndarray]) -> dict:
    """Mean absolute RGB difference inside and outside the region's projection (bool masks), over all views."""
    diff = np.concatenate([np.abs(e - o).mean(axis=-1).ravel() for o, e in zip(original, edited)])
    inside = np.concatenate([m.ravel() for m in masks])
    outside = diff[~inside]
    return {
        "inside_mean_abs": float(diff[inside].mean()) if inside.any() else float("nan"),
        "outside_mean_abs": float(outside.mean()) if len(outside) else float("nan"),
        "outside_p99_abs": float(np.percentile(outside, 99)) if len(outside) else float("nan"),
        "region_pixels": int(inside.sum()),
        "pixels": int(len(diff)),
    }
