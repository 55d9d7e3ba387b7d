"""Multi-resolution hash-grid encoding (Instant-NGP), pure PyTorch, in tiny-cuda-nn's conventions.

Level l has scale s_l = base * b**l - 1 and resolution ceil(s_l) + 1; a point x in [0,1]^3 sits at
x * s_l + 0.5 in its grid. Levels whose dense grid fits in the table are indexed densely, finer ones
through the spatial hash XOR_d(c_d * pi_d) with pi = (1, 2654435761, 805459861) in uint32 arithmetic.
The 8 corner features are blended trilinearly. All levels share one parameter table laid out
exactly like tiny-cuda-nn's (level offsets, entry-major, features contiguous), so the same
parameters give the same encoding in both backends; `backend="auto"` uses tiny-cuda-nn for CUDA
inputs when it is importable and the pure-torch path everywhere else.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from pfavatar.nerf.config import HashGridConfig

PRIMES = (1, 2654435761, 805459861)

try:  # optional CUDA acceleration; never required
    import tinycudann as _tcnn  # type: ignore
except Exception:  # noqa: BLE001 - any import failure means "not available"
    _tcnn = None


def level_layout(cfg: HashGridConfig) -> list[tuple[float, int, int, bool]]:
    """Per level: (scale, resolution, table entries, hashed?) following tiny-cuda-nn's rules."""
    layout = []
    log2_b = math.log2(cfg.per_level_scale)
    for level in range(cfg.n_levels):
        scale = 2.0 ** (level * log2_b) * cfg.base_resolution - 1.0
        res = math.ceil(scale) + 1
        dense = res**3
        entries = min(-(-dense // 8) * 8, 2**cfg.log2_table_size)
        layout.append((scale, res, entries, dense > entries))
    return layout


class UntrainedGrid(nn.Module):
    """A freshly initialised hash grid without the lookups: its table is uniform in +-1e-4 at
    init, so its features are zero to 1e-4 and a field's output (density, colour) is the same to
    that order. The untextured body renders through this in about a quarter of the time."""

    def __init__(self, output_dim: int):
        super().__init__()
        self.output_dim = output_dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.new_zeros(x.shape[0], self.output_dim)


class HashGrid(nn.Module):
    """x (N, 3) in [0, 1]^3 -> features (N, n_levels * features_per_level)."""

    def __init__(self, cfg: HashGridConfig, dtype: torch.dtype = torch.float32):
        super().__init__()
        self.cfg = cfg
        layout = level_layout(cfg)
        sizes = [n for _, _, n, _ in layout]
        offsets = [0]
        for n in sizes[:-1]:
            offsets.append(offsets[-1] + n)
        self.n_levels = cfg.n_levels
        self.n_features = cfg.features_per_level
        self.output_dim = cfg.n_levels * cfg.features_per_level
        self.register_buffer("scales", torch.tensor([s for s, _, _, _ in layout], dtype=torch.float64), persistent=False)
        self.register_buffer("sizes", torch.tensor(sizes), persistent=False)
        self.register_buffer("offsets", torch.tensor(offsets), persistent=False)
        hashed = [h for _, _, _, h in layout]
        self.n_dense = hashed.index(True) if True in hashed else len(hashed)  # dense levels come first
        if any(hashed[self.n_dense:]) != all(hashed[self.n_dense:]):
            raise ValueError("hash grid: a dense level after a hashed one")
        res = torch.tensor([r for _, r, _, _ in layout][: self.n_dense], dtype=torch.long)
        self.register_buffer("dense_strides", torch.stack([torch.ones_like(res), res, res * res], -1), persistent=False)
        self.register_buffer("primes", torch.tensor(PRIMES), persistent=False)
        self.table = nn.Parameter(torch.empty(sum(sizes), cfg.features_per_level, dtype=dtype).uniform_(-1e-4, 1e-4))
        object.__setattr__(self, "_tcnn", None)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self._use_tcnn(x):
            return self._forward_tcnn(x)
        return self._forward_torch(x)

    def _forward_torch(self, x: torch.Tensor) -> torch.Tensor:
        # layout (axis/corner, level, point): the point dimension innermost keeps every op contiguous
        n, levels, k = x.shape[0], self.n_levels, self.n_dense
        dtype = self.table.dtype
        pos = self.scales.to(dtype)[None, :, None] * x.to(dtype).T[:, None, :] + 0.5  # (3, L, N)
        base = torch.floor(pos)
        frac = pos - base  # the gradient w.r.t. x flows through frac (floor has none)
        lo = base.long()
        # index arithmetic on the 8 corners in int32 (every partial term is below 2**24 after masking)
        idx = torch.empty(2, 2, 2, levels, n, dtype=torch.int32, device=x.device)
        if k:  # dense levels: c0 + c1 * res + c2 * res**2 (wrapped like tiny-cuda-nn at the far border)
            st = self.dense_strides.T[:, :, None]  # (3, k, 1)
            c = lo[:, :k] * st
            c0, c1, c2 = (torch.stack([c[d], c[d] + st[d]]).int() for d in range(3))
            dense = (c0[:, None, None] + c1[None, :, None] + c2[None, None, :]) % self.sizes[:k, None].int()
            idx[..., :k, :] = dense + self.offsets[:k, None].int()
        if k < levels:  # hashed levels: XOR_d (c_d * pi_d mod 2**32) mod T; the mask distributes over XOR
            hl = lo[:, k:]
            mask = self.sizes[k:, None] - 1  # table sizes are powers of two here
            c0, c1, c2 = (((torch.stack([hl[d], hl[d] + 1]) * PRIMES[d]) & mask).int() for d in range(3))
            idx[..., k:, :] = (c0[:, None, None] ^ c1[None, :, None] ^ c2[None, None, :]) + self.offsets[k:, None].int()
        idx = idx.reshape(8, levels, n).long()  # int64: index_select's backward is ~10x slower with int32
        w0, w1, w2 = (torch.stack([1.0 - frac[d], frac[d]]) for d in range(3))  # (2, L, N) each
        w = (w0[:, None, None] * w1[None, :, None] * w2[None, None, :]).reshape(8, levels, n, 1)
        feats = self.table.index_select(0, idx.reshape(-1)).reshape(8, levels, n, self.n_features)
        out = (feats * w).sum(dim=0)  # (L, N, F)
        return out.permute(1, 0, 2).reshape(n, self.output_dim)

    # ---- tiny-cuda-nn path (CUDA only, optional) ----
    def _use_tcnn(self, x: torch.Tensor) -> bool:
        backend = self.cfg.backend
        if backend == "tcnn" and (_tcnn is None or not x.is_cuda):  # asked for: never a silent fallback
            why = "tinycudann cannot be imported (envs/requirements-cuda.txt)" if _tcnn is None else f"the field is on {x.device}"
            raise RuntimeError(f"nerf.field.hash_grid.backend is 'tcnn' but {why}")
        return backend != "torch" and x.is_cuda and _tcnn is not None

    def _forward_tcnn(self, x: torch.Tensor) -> torch.Tensor:
        """Same encoding through tiny-cuda-nn, reading our table as its (identically laid out) params.

        Untested here (no CUDA build on the development machines); tests/nerf compares it with the
        torch path whenever tinycudann imports.
        """
        if self._tcnn is None:
            enc = _tcnn.Encoding(
                3,
                {
                    "otype": "HashGrid",
                    "n_levels": self.cfg.n_levels,
                    "n_features_per_level": self.cfg.features_per_level,
                    "log2_hashmap_size": self.cfg.log2_table_size,
                    "base_resolution": self.cfg.base_resolution,
                    "per_level_scale": self.cfg.per_level_scale,
                    "interpolation": "Linear",
                },
                dtype=torch.float32,
            )
            object.__setattr__(self, "_tcnn", enc.to(x.device))  # not a submodule: state_dict stays ours
        self._tcnn._parameters["params"] = self.table.float().reshape(-1)  # gradients flow to self.table
        return self._tcnn(x.float().clamp(0.0, 1.0)).to(self.table.dtype)
