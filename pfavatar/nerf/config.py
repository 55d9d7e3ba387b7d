"""Typed config of the avatar NeRF: hash grid, MLPs, mesh prior, occupancy grid, renderer, export.

One frozen dataclass per concern, gathered in `NerfConfig` (the `nerf:` section of
config/config.yaml). The BoothAvatar stage builds its field, occupancy grid and renderer from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as _default
from typing import Annotated, Literal

from annotated_types import Ge, Interval, Le

from pfavatar.config import Count, Elevation, FieldOfView, Fraction, NonNegative, NonNegativeInt, Positive


@dataclass(frozen=True)
class HashGridConfig:
    n_levels: Count = 16  # resolution levels of the multi-resolution hash encoding
    features_per_level: Count = 2  # feature channels stored per table entry
    log2_table_size: Annotated[int, Interval(ge=4, le=24)] = 17  # entries per level = 2**this (Instant-NGP uses 19; 17 keeps CPU Adam fast)
    base_resolution: Annotated[int, Ge(2)] = 16  # grid resolution of the coarsest level (over the longest bbox side)
    max_resolution: Annotated[int, Ge(2)] = 1024  # grid resolution of the finest level (1024 over ~2 m: ~2 mm cells)
    backend: Literal["auto", "torch", "tcnn"] = "auto"  # auto: tiny-cuda-nn on CUDA when importable, else pure torch

    def __post_init__(self):
        if self.max_resolution < self.base_resolution:
            raise ValueError("base_resolution <= max_resolution is required")

    @property
    def per_level_scale(self) -> float:
        """Growth factor b between levels: base * b**(L-1) = max."""
        if self.n_levels == 1:
            return 1.0
        return math.exp(math.log(self.max_resolution / self.base_resolution) / (self.n_levels - 1))


@dataclass(frozen=True)
class MeshPriorConfig:
    sigma_inside: Positive = 100.0  # density (1/m) inside the body mesh at initialization: ~opaque through 5 cm
    shell_width: Positive = 0.003  # metres: width of the smooth sigmoid shell around the mesh surface
    surface_offset: NonNegative = 0.003  # metres the shell is moved inward: its outer half alone turns a grazing ray half opaque 3-5 mm outside the mesh, so the untrained field would render the body that much wider than its mesh (0 = the shell centred on the surface)
    min_log_bias: Annotated[float, Le(0)] = -8.0  # floor of the log-density bias far outside the body (keeps growth possible)
    grid_resolution: Annotated[int, Ge(8)] = 128  # SDF/bias grid cells along the longest bbox side (trilinearly sampled)
    padding: NonNegative = 0.12  # metres added around the mesh bbox to form the field's bbox (hair, clothes)


@dataclass(frozen=True)
class FieldConfig:
    hash_grid: HashGridConfig = _default(default_factory=HashGridConfig)
    hidden_dim: Count = 64  # width of the density and colour MLPs
    geo_feature_dim: Count = 15  # features passed from the density MLP to the colour MLP
    density_activation: Literal["trunc_exp", "softplus"] = "trunc_exp"  # raw + prior bias -> density
    precision: Literal["fp32", "bf16", "fp16"] = "fp32"  # the MLPs' compute (autocast); weights, optimizer state and densities stay fp32 (fp16: CUDA only)
    mesh_prior: MeshPriorConfig = _default(default_factory=MeshPriorConfig)


@dataclass(frozen=True)
class OccupancyConfig:
    resolution: Annotated[int, Ge(4)] = 64  # cells along the longest bbox side (other sides proportional)
    threshold: NonNegative = 1.0  # density (1/m) above which a cell is occupied (alpha ~0.01 at a 1 cm step)
    decay: Annotated[float, Interval(gt=0, le=1)] = 0.95  # EMA decay of each cell's density between updates (Instant-NGP)
    dilation: NonNegativeInt = 1  # occupied cells grown by this many cells so the field can grow and nothing thin is culled
    update_every: Count = 16  # training steps between grid updates
    warmup_steps: NonNegativeInt = 256  # before this step every cell is re-evaluated; afterwards a random quarter


@dataclass(frozen=True)
class RenderConfig:
    step_size: Positive = 0.01  # metres between samples along a ray (uniform marching through the bbox)
    max_steps: Count = 512  # cap on candidate samples per ray
    early_stop_transmittance: Annotated[float, Interval(ge=0, lt=1)] = 1e-3  # stop a ray once its transmittance drops below this (0: never)
    march_block: Count = 16  # samples per ray evaluated per early-termination round
    chunk_rays: Count = 32768  # rays rendered per chunk (bounds memory at any resolution)
    train_background: Literal["random", "white", "black"] = "random"  # background while training
    export_background: tuple[Fraction, Fraction, Fraction] = (1.0, 1.0, 1.0)  # RGB background of exported renders


@dataclass(frozen=True)
class ExportConfig:
    turntable_frames: Count = 60  # frames of the turntable video (one revolution)
    turntable_fps: Count = 20  # frames per second of the turntable mp4
    turntable_size: Annotated[int, Ge(16)] = 512  # turntable frame width and height in pixels
    orbit_elevation_deg: Elevation = 5.0  # camera elevation of orbit renders
    orbit_radius: Positive = 3.0  # metres from the body centre
    orbit_fov_deg: FieldOfView = 40.0  # vertical field of view of orbit renders
    mesh_resolution: Annotated[int, Ge(8)] = 192  # marching-cubes cells along the longest bbox side
    mesh_density_level: Positive = 20.0  # iso-level of density (1/m) for the extracted surface


@dataclass(frozen=True)
class NerfConfig:
    """The `nerf:` config section (used by BoothAvatar and the NeRF tools)."""

    field: FieldConfig = _default(default_factory=FieldConfig)
    occupancy: OccupancyConfig = _default(default_factory=OccupancyConfig)
    render: RenderConfig = _default(default_factory=RenderConfig)
    export: ExportConfig = _default(default_factory=ExportConfig)
