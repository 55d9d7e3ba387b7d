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
def astronaut() -> np.ndarray:
    import skimage.data

    return skimage.data.astronaut()
