"""Shared fixtures: real photographs (scikit-image) and small albums built at test time."""

from __future__ import annotations

import os

import numpy as np
import pytest

from pfavatar.testing.accelerator import register as register_standin

os.environ.setdefault("HF_HUB_OFFLINE", "1")

# The stand-in accelerator must exist before the first backward pass of the process: autograd
# sizes its per-device queues then.
register_standin()


@pytest.fixture(scope="session")
def make_album(tmp_path_factory):
    """A builder of synthetic albums: (SynthConfig, name) -> the album folder, fresh for each call."""
    from pfavatar.synth.generator import generate

    def make(cfg, name: str):
        out = tmp_path_factory.mktemp(name) / name
        out.mkdir()
        generate(cfg, name, out)
        return out

    return make


@pytest.fixture(scope="session")
def astronaut() -> np.ndarray:
    import skimage.data

    return skimage.data.astronaut()
