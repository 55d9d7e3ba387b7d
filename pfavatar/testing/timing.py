"""Shared by the benchmark scripts: stand-in training tuples and device timing."""

from __future__ import annotations

import torch

from pfavatar.diffusion.data import TupleSet


def fake_tuples(n: int, res: int, kind: str) -> TupleSet:
    g = torch.Generator().manual_seed(1)
    return TupleSet(
        ids=[f"{kind}{i}" for i in range(n)], kinds=[kind] * n, captions=["a photo of sks woman, front view, full body"] * n,
        images=torch.rand(n, 3, res, res, generator=g) * 2 - 1, controls=torch.rand(n, 3, res, res, generator=g),
        masks=torch.ones(n, 1, res, res),
    )


def sync(device):
    if device.type == "cuda":
        torch.cuda.synchronize()
