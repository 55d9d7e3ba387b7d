"""Hash-grid encoding: matches a literal per-point implementation, gradients check numerically."""

from __future__ import annotations

import math

import pytest
import torch

from pfavatar.nerf.config import HashGridConfig
from pfavatar.nerf.hashgrid import PRIMES, HashGrid, level_layout


def reference_encoding(grid: HashGrid, x: torch.Tensor) -> torch.Tensor:
    """Instant-NGP's encoding written point by point, level by level (tiny-cuda-nn's rules)."""
    out = []
    offset = 0
    for scale, res, size, hashed in level_layout(grid.cfg):
        feats = []
        for p in x.tolist():
            pos = [c * scale + 0.5 for c in p]
            base = [math.floor(c) for c in pos]
            frac = [c - b for c, b in zip(pos, base)]
            acc = torch.zeros(grid.n_features, dtype=grid.table.dtype)
            for corner in range(8):
                c = [base[d] + ((corner >> d) & 1) for d in range(3)]
                if hashed:
                    idx = 0
                    for d in range(3):
                        idx ^= (c[d] * PRIMES[d]) & 0xFFFFFFFF
                else:
                    idx = c[0] + c[1] * res + c[2] * res * res
                w = 1.0
                for d in range(3):
                    w *= frac[d] if (corner >> d) & 1 else 1 - frac[d]
                acc = acc + w * grid.table[offset + idx % size]
            feats.append(acc)
        out.append(torch.stack(feats))
        offset += size
    return torch.stack(out, dim=1).reshape(len(x), -1)


def test_matches_reference_on_dense_and_hashed_levels():
    cfg = HashGridConfig(n_levels=4, features_per_level=2, log2_table_size=11, base_resolution=4, max_resolution=64)
    layout = level_layout(cfg)
    assert [h for *_, h in layout] == [False, False, True, True]  # both indexing schemes are exercised
    torch.manual_seed(0)
    grid = HashGrid(cfg, dtype=torch.float64)
    with torch.no_grad():
        grid.table.uniform_(-1, 1)
    x = torch.rand(20, 3, dtype=torch.float64)
    x[0] = torch.tensor([0.0, 1.0, 1.0], dtype=torch.float64)  # the far border wraps like tiny-cuda-nn
    assert torch.allclose(grid(x), reference_encoding(grid, x), atol=1e-12)


def test_growth_factor_reaches_max_resolution():
    cfg = HashGridConfig(n_levels=16, base_resolution=16, max_resolution=2048)
    assert cfg.per_level_scale == pytest.approx(1.3819, abs=1e-4)  # Instant-NGP's b for 16..2048
    scales = [s for s, *_ in level_layout(cfg)]
    assert scales[0] == pytest.approx(15.0) and scales[-1] == pytest.approx(2047.0)


def test_gradcheck_table_and_positions():
    cfg = HashGridConfig(n_levels=3, features_per_level=2, log2_table_size=6, base_resolution=2, max_resolution=16)
    torch.manual_seed(0)
    grid = HashGrid(cfg, dtype=torch.float64)
    with torch.no_grad():
        grid.table.uniform_(-1, 1)
    x = (torch.rand(6, 3, dtype=torch.float64) * 0.9 + 0.05).requires_grad_(True)

    def f(table, pts):
        return torch.func.functional_call(grid, {"table": table}, (pts,))

    assert torch.autograd.gradcheck(f, (grid.table.detach().clone().requires_grad_(True), x), eps=1e-6, atol=1e-6)


def test_tcnn_backend_matches_torch_when_available():
    from pfavatar.nerf import hashgrid

    if hashgrid._tcnn is None or not torch.cuda.is_available():
        pytest.skip("tiny-cuda-nn / CUDA not available")
    cfg = HashGridConfig(n_levels=8, log2_table_size=14, backend="tcnn")
    grid = HashGrid(cfg).cuda()
    with torch.no_grad():
        grid.table.uniform_(-1, 1)
    x = torch.rand(4096, 3, device="cuda")
    ref = grid._forward_torch(x)
    assert torch.allclose(grid(x), ref, atol=1e-3)
