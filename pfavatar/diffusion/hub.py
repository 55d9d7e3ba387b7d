"""Hub ids without a wait: a model already in the local cache loads offline; one that is not
cached needs the hub, which gets one short connection attempt before the stage stops with a
message naming the config key (diffusers' own retries on an offline machine take minutes).
"""

from __future__ import annotations

import socket
from urllib.parse import urlparse

from pfavatar.errors import PfavatarError

CONNECT_TIMEOUT_S = 3.0
# the file that marks a cached copy: a diffusers pipeline folder, or a single model (ControlNet)
MARKER = {"diffusion.base_model": "model_index.json", "diffusion.controlnet": "config.json"}


def is_cached(repo_id: str, key: str, revision: str = "") -> bool:
    from huggingface_hub import try_to_load_from_cache

    found = try_to_load_from_cache(repo_id, MARKER.get(key, "config.json"), revision=revision or None)
    return isinstance(found, str)


def hub_reachable(timeout_s: float = CONNECT_TIMEOUT_S) -> tuple[bool, str]:
    """One TCP connection attempt to the configured hub endpoint (HF_ENDPOINT)."""
    from huggingface_hub import constants

    url = urlparse(constants.ENDPOINT)
    host = url.hostname or "huggingface.co"
    port = url.port or (443 if url.scheme == "https" else 80)
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
        return True, f"{host}:{port}"
    except OSError:
        return False, f"{host}:{port}"


def check_hub_source(repo_id: str, key: str, revision: str = "", offline: bool = False) -> bool:
    """-> local_files_only for `repo_id`: True when cached; False when the hub answers.
    Raises PfavatarError (naming `key`) when neither holds."""
    if is_cached(repo_id, key, revision):
        return True
    if offline:
        reason = "HF_HUB_OFFLINE is set"
    else:
        ok, where = hub_reachable()
        if ok:
            return False
        reason = f"the hub ({where}) cannot be reached"
    raise PfavatarError(
        f"{key}: {repo_id!r} is not in the local Hugging Face cache and {reason}. Set {key} to a local "
        f"diffusers folder (relative to the repository root or absolute), run once on a machine with network "
        f"to cache it, or try the chain without weights: give the subject `profile: demo` in "
        f"config/config.yaml (a tiny random model: the avatar's look then comes from the photos alone)"
    )
