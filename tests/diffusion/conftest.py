"""Fixtures: the tiny backend (built once per session), a fake album, a small prior set."""

from __future__ import annotations

from pathlib import Path

import pytest

from cb_support import RES, write_album, write_pose_folder
from pfavatar.diffusion.backends import DiffusionConfig


@pytest.fixture(scope="session")
def backend(tmp_path_factory) -> DiffusionConfig:
    cache = tmp_path_factory.mktemp("diffusion_cache")
    return DiffusionConfig(base_model="tiny", controlnet="tiny", builtin_cache=str(cache), device="cpu")


@pytest.fixture(scope="session")
def album_json(tmp_path_factory) -> Path:
    return write_album(tmp_path_factory.mktemp("results"))


@pytest.fixture(scope="session")
def prior_dir(tmp_path_factory, backend) -> Path:
    from pfavatar.diffusion.priors import PriorsConfig, generate_priors

    out = tmp_path_factory.mktemp("priors") / "woman_test"
    poses = write_pose_folder(out.parent / "poses", n=4)
    generate_priors(PriorsConfig(num_images=4, resolution=RES, steps=2, batch_size=4, poses=str(poses)), backend, "woman", True, out)
    return out


@pytest.fixture(scope="session")
def vanilla_prior_dir(tmp_path_factory, backend) -> Path:
    from pfavatar.diffusion.priors import PriorsConfig, generate_priors

    out = tmp_path_factory.mktemp("priors") / "woman_vanilla"
    poses = write_pose_folder(out.parent / "poses", n=2)
    generate_priors(PriorsConfig(num_images=2, resolution=RES, steps=2, batch_size=2, poses=str(poses)), backend, "woman", False, out)
    return out


@pytest.fixture(autouse=True)
def one_thread():
    """Tiny models run fastest on one thread (and do not fight other work on a 2-core box)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
