"""Typed config of the avatar NeRF: hash grid, MLPs, mesh prior, occupancy grid, renderer, export.

One frozen dataclass per concern, gathered in `NerfConfig` (the `nerf:` section of
config/config.yaml). The BoothAvatar stage builds its field, occupancy grid and renderer from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as _default
from typing import Literal


@dataclass(frozen=True)
class HashGridConfig:
    n_levels: int = 16  # resolution levels of the multi-resolution hash encoding
    features_per_level: int = 2  # feature channels stored per table entry
    log2_table_size: int = 17  # entries per level = 2**this (Instant-NGP uses 19; 17 keeps CPU Adam fast)
    base_resolution: int = 16  # grid resolution of the coarsest level (over the longest bbox side)
    max_resolution: int = 1024  # grid resolution of the finest level (1024 over ~2 m: ~2 mm cells)
    backend: Literal["auto", "torch", "tcnn"] = "auto"  # auto: tiny-cuda-nn on CUDA when importable, else pure torch

    def __post_init__(self):
        if self.n_levels < 1 or self.features_per_level < 1 or not 4 <= self.log2_table_size <= 24:
            raise ValueError("n_levels >= 1, features_per_level >= 1, 4 <= log2_table_size <= 24 are required")
        if self.base_resolution < 2 or self.max_resolution < self.base_resolution:
            raise ValueError("2 <= base_resolution <= max_resolution is required")

    @property
    def per_level_scale(self) -> float:
        """Growth factor b between levels: base * b**(L-1) = max."""
        if self.n_levels == 1:
            return 1.0
        return math.exp(math.log(self.max_resolution / self.base_resolution) / (self.n_levels - 1))


@dataclass(frozen=True)
class MeshPriorConfig:
    sigma_inside: float = 100.0  # density (1/m) inside the body mesh at initialization: ~opaque through 5 cm
    shell_width: float = 0.01  # metres: width of the smooth sigmoid shell around the mesh surface
    min_log_bias: float = -8.0  # floor of the log-density bias far outside the body (keeps growth possible)
    grid_resolution: int = 96  # SDF/bias grid cells along the longest bbox side (trilinearly sampled)
    padding: float = 0.12  # metres added around the mesh bbox to form the field's bbox (hair, clothes)

    def __post_init__(self):
        if self.sigma_inside <= 0 or self.shell_width <= 0 or self.grid_resolution < 8 or self.padding < 0:
            raise ValueError("sigma_inside > 0, shell_width > 0, grid_resolution >= 8, padding >= 0 are required")


@dataclass(frozen=True)
class FieldConfig:
    hash_grid: HashGridConfig = _default(default_factory=HashGridConfig)
    hidden_dim: int = 64  # width of the density and colour MLPs
    geo_feature_dim: int = 15  # features passed from the density MLP to the colour MLP
    density_activation: Literal["trunc_exp", "softplus"] = "trunc_exp"  # raw + prior bias -> density
    mesh_prior: MeshPriorConfig = _default(default_factory=MeshPriorConfig)

    def __post_init__(self):
        if self.hidden_dim < 1 or self.geo_feature_dim < 1:
            raise ValueError("hidden_dim >= 1 and geo_feature_dim >= 1 are required")


@dataclass(frozen=True)
class OccupancyConfig:
    resolution: int = 64  # cells along the longest bbox side (other sides proportional)
    threshold: float = 1.0  # density (1/m) above which a cell is occupied (alpha ~0.01 at a 1 cm step)
    decay: float = 0.95  # EMA decay of each cell's density between updates (Instant-NGP)
    dilation: int = 1  # occupied cells grown by this many cells so the field can grow and nothing thin is culled
    update_every: int = 16  # training steps between grid updates
    warmup_steps: int = 256  # before this step every cell is re-evaluated; afterwards a random quarter

    def __post_init__(self):
        if self.resolution < 4 or self.threshold < 0 or not 0 < self.decay <= 1 or self.dilation < 0:
            raise ValueError("resolution >= 4, threshold >= 0, 0 < decay <= 1, dilation >= 0 are required")
        if self.update_every < 1 or self.warmup_steps < 0:
            raise ValueError("update_every >= 1 and warmup_steps >= 0 are required")


@dataclass(frozen=True)
class RenderConfig:
    step_size: float = 0.01  # metres between samples along a ray (uniform marching through the bbox)
    max_steps: int = 512  # cap on candidate samples per ray
    early_stop_transmittance: float = 1e-3  # stop a ray once its transmittance drops below this (0: never)
    march_block: int = 16  # samples per ray evaluated per early-termination round
    chunk_rays: int = 32768  # rays rendered per chunk (bounds memory at any resolution)
    train_background: Literal["random", "white", "black"] = "random"  # background while training
    export_background: tuple[float, float, float] = (1.0, 1.0, 1.0)  # RGB background of exported renders

    def __post_init__(self):
        if self.step_size <= 0 or self.max_steps < 1 or self.march_block < 1 or self.chunk_rays < 1:
            raise ValueError("step_size > 0, max_steps >= 1, march_block >= 1, chunk_rays >= 1 are required")
        if not 0 <= self.early_stop_transmittance < 1:
            raise ValueError("0 <= early_stop_transmittance < 1 is required")


@dataclass(frozen=True)
class ExportConfig:
    turntable_frames: int = 60  # frames of the turntable video (one revolution)
    turntable_fps: int = 20  # frames per second of the turntable mp4
    turntable_size: int = 512  # turntable frame width and height in pixels
    orbit_elevation_deg: float = 5.0  # camera elevation of orbit renders
    orbit_radius: float = 3.0  # metres from the body centre
    orbit_fov_deg: float = 40.0  # vertical field of view of orbit renders
    mesh_resolution: int = 192  # marching-cubes cells along the longest bbox side
    mesh_density_level: float = 20.0  # iso-level of density (1/m) for the extracted surface

    def __post_init__(self):
        if self.turntable_frames < 1 or self.turntable_fps < 1 or self.turntable_size < 16 or self.mesh_resolution < 8:
            raise ValueError("turntable_frames/fps >= 1, turntable_size >= 16, mesh_resolution >= 8 are required")


@dataclass(frozen=True)
class NerfConfig:
    """The `nerf:` config section (used by BoothAvatar and the NeRF tools)."""

    field: FieldConfig = _default(default_factory=FieldConfig)
    occupancy: OccupancyConfig = _default(default_factory=OccupancyConfig)
    render: RenderConfig = _default(default_factory=RenderConfig)
    export: ExportConfig = _default(default_factory=ExportConfig)
