"""Backends: the tiny model loads through the local-folder path; missing weights name the key."""

import time

import pytest
import torch

from pfavatar.diffusion.backends import DiffusionConfig, load_components, resolve_source
from pfavatar.errors import ConfigError, PfavatarError


def test_tiny_is_a_local_folder_loaded_like_a_users(backend):
    src, local = resolve_source("tiny", "diffusion.base_model", backend)
    assert local
    via_tiny = load_components(backend)
    cn_src, _ = resolve_source("tiny", "diffusion.controlnet", backend)
    via_path = load_components(DiffusionConfig(base_model=src, controlnet=cn_src, device="cpu"))
    for name in ("unet", "vae", "text_encoder", "controlnet"):
        a, b = getattr(via_tiny, name).state_dict(), getattr(via_path, name).state_dict()
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), name
    assert via_tiny.tokenizer.model_max_length == 77
    ids = via_tiny.tokenizer(["a photo of sks woman"]).input_ids[0]
    assert ids[0] == via_tiny.tokenizer.bos_token_id and ids[-1] == via_tiny.tokenizer.eos_token_id
    assert via_tiny.unet.config.block_out_channels == (32, 64) or list(via_tiny.unet.config.block_out_channels) == [32, 64]


def test_missing_model_folder_names_the_key(tmp_path):
    cfg = DiffusionConfig(base_model=str(tmp_path / "no_such_model"), controlnet="tiny", builtin_cache=str(tmp_path))
    with pytest.raises(ConfigError, match=r"diffusion\.base_model.*not found"):
        load_components(cfg)


def test_missing_controlnet_folder_names_the_key(backend, tmp_path):
    cfg = DiffusionConfig(base_model="tiny", controlnet=str(tmp_path / "nope"), builtin_cache=backend.builtin_cache)
    with pytest.raises(ConfigError, match=r"diffusion\.controlnet"):
        load_components(cfg)


def test_incomplete_folder_gives_clear_error(tmp_path):
    (tmp_path / "half").mkdir()
    cfg = DiffusionConfig(base_model=str(tmp_path / "half"), controlnet="tiny", builtin_cache=str(tmp_path))
    with pytest.raises(PfavatarError, match=r"diffusion\.base_model: cannot load .*not a complete diffusers model"):
        load_components(cfg, pose_conditioning=False)


def test_uncached_hub_id_offline_fails_at_once_naming_key_and_demo_profile(tmp_path, monkeypatch):
    from huggingface_hub import constants

    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setattr(constants, "HF_HUB_CACHE", str(tmp_path / "hub"))
    cfg = DiffusionConfig(base_model="someone/not-a-cached-model", builtin_cache=str(tmp_path))
    with pytest.raises(PfavatarError, match=r"diffusion\.base_model: 'someone/not-a-cached-model' is not in the local .*HF_HUB_OFFLINE.*profile: demo"):
        load_components(cfg, pose_conditioning=False)


def test_unreachable_hub_fails_within_seconds(tmp_path, monkeypatch):
    from huggingface_hub import constants

    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
    monkeypatch.setattr(constants, "HF_HUB_CACHE", str(tmp_path / "hub"))
    monkeypatch.setattr(constants, "ENDPOINT", "http://127.0.0.1:9")  # nothing listens: refused at once
    started = time.monotonic()
    with pytest.raises(PfavatarError, match=r"diffusion\.controlnet: .*the hub \(127\.0\.0\.1:9\) cannot be reached"):
        resolve_source("someone/some-controlnet", "diffusion.controlnet", DiffusionConfig())
    assert time.monotonic() - started < 5


def test_cached_hub_id_loads_offline(tmp_path, monkeypatch):
    from huggingface_hub import constants

    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
    monkeypatch.setattr(constants, "HF_HUB_CACHE", str(tmp_path / "hub"))
    monkeypatch.setattr(constants, "ENDPOINT", "http://127.0.0.1:9")
    repo = tmp_path / "hub" / "models--someone--cached-model"
    (repo / "refs").mkdir(parents=True)
    (repo / "refs" / "main").write_text("0" * 40)
    (repo / "snapshots" / ("0" * 40)).mkdir(parents=True)
    (repo / "snapshots" / ("0" * 40) / "model_index.json").write_text("{}")
    assert resolve_source("someone/cached-model", "diffusion.base_model", DiffusionConfig()) == ("someone/cached-model", True)
