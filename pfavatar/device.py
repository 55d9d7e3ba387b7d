"""The one torch device of every torch stage (`diffusion.device`): the diffusion models, the
avatar's NeRF (training, render, export, try-on, animation, reenactment) and the evaluation.

"auto" is CUDA when available, else the CPU. An explicit accelerator that is not there is a
ConfigError naming the key: the product never falls back to the CPU on its own.
"""

from __future__ import annotations

import re

import torch

from pfavatar.errors import ConfigError

KEY = "diffusion.device"


def accelerators() -> tuple[str, ...]:
    """Device types besides the CPU: CUDA, and a renamed PrivateUse1 backend when one is registered."""
    name = torch._C._get_privateuse1_backend_name()
    return ("cuda",) if name == "privateuseone" else ("cuda", name)


def check_spec(spec: str) -> None:
    """A ValueError unless `spec` is auto, cpu or <accelerator>[:N]."""
    if not re.fullmatch(rf"auto|cpu|({'|'.join(map(re.escape, accelerators()))})(:\d+)?", spec):
        raise ValueError(f"device: {spec!r} is not auto, cpu, cuda or cuda:N")


def resolve_device(spec: str) -> torch.device:
    """The torch device of a `diffusion.device` value."""
    try:
        check_spec(spec)
    except ValueError as exc:
        raise ConfigError(f"{KEY}: {exc}") from None
    if spec == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    device = torch.device(spec)
    if device.type != "cpu":
        module = getattr(torch, device.type, None)
        if module is None or not module.is_available():
            raise ConfigError(f"{KEY}: {spec!r} requested but {device.type.upper()} is not available "
                              "(set it to auto or cpu to run on the CPU)")
        if device.index is not None and device.index >= module.device_count():
            raise ConfigError(f"{KEY}: {spec!r} requested but there are {module.device_count()} {device.type} devices")
    return device
