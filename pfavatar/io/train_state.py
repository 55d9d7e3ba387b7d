"""Training state for resume, one format for every trainer: parameters, optimizer moments, RNG
states, loss history.

Stored as one safetensors file (tensors) plus one JSON (step, param-group settings, history),
written atomically together in a folder, so a run killed at any moment resumes from the last
complete checkpoint. Nothing is pickled.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file

from pfavatar.io.atomic import atomic_dir


def optimizer_tensors(opt: torch.optim.Optimizer) -> tuple[dict[str, torch.Tensor], dict]:
    """An optimizer's state as named tensors (moments) + JSON-able metadata (steps, groups)."""
    sd = opt.state_dict()
    tensors, scalars = {}, {}
    for pid, st in sd["state"].items():
        for k, v in st.items():
            if torch.is_tensor(v):
                tensors[f"optim.{pid}.{k}"] = v.detach().cpu().contiguous()
            else:
                scalars[f"{pid}.{k}"] = v
    groups = [{k: v for k, v in g.items()} for g in sd["param_groups"]]
    return tensors, {"scalars": scalars, "param_groups": groups}


def restore_optimizer(opt: torch.optim.Optimizer, tensors: dict[str, torch.Tensor], meta: dict) -> None:
    """Inverse of `optimizer_tensors`."""
    state: dict[int, dict] = {}
    for name, v in tensors.items():
        if name.startswith("optim."):
            _, pid, k = name.split(".", 2)
            state.setdefault(int(pid), {})[k] = v
    for name, v in meta["scalars"].items():
        pid, k = name.split(".", 1)
        state.setdefault(int(pid), {})[k] = v
    opt.load_state_dict({"state": state, "param_groups": meta["param_groups"]})


def save_state(
    folder: str | Path,
    step: int,
    modules: dict[str, torch.nn.Module],
    optimizer: torch.optim.Optimizer,
    generators: dict[str, torch.Generator],
    extra: dict,
) -> None:
    """Write `folder` (replacing it atomically) with everything needed to resume at `step`."""
    tensors: dict[str, torch.Tensor] = {}
    for prefix, mod in modules.items():
        for k, v in mod.state_dict().items():
            tensors[f"{prefix}.{k}"] = v.detach().cpu().contiguous()
    opt_tensors, opt_meta = optimizer_tensors(optimizer)
    tensors.update(opt_tensors)
    for name, g in generators.items():
        tensors[f"rng.{name}"] = g.get_state()
    meta = {"step": step, "optimizer": opt_meta, "extra": extra}
    with atomic_dir(folder) as tmp:
        save_file(tensors, str(tmp / "state.safetensors"))
        (tmp / "state.json").write_text(json.dumps(meta))


def load_state(
    folder: str | Path,
    modules: dict[str, torch.nn.Module],
    optimizer: torch.optim.Optimizer,
    generators: dict[str, torch.Generator],
) -> tuple[int, dict]:
    """Restore what `save_state` wrote; returns (step, extra)."""
    folder = Path(folder)
    tensors = load_file(str(folder / "state.safetensors"))
    meta = json.loads((folder / "state.json").read_text())
    for prefix, mod in modules.items():
        sub = {k[len(prefix) + 1 :]: v for k, v in tensors.items() if k.startswith(prefix + ".")}
        mod.load_state_dict(sub)
    restore_optimizer(optimizer, tensors, meta["optimizer"])
    for name, g in generators.items():
        g.set_state(tensors[f"rng.{name}"])
    return int(meta["step"]), meta["extra"]


def has_state(folder: str | Path, fingerprint: str | None = None) -> bool:
    """A complete state is there (and, given a fingerprint, it was saved by the same run setup)."""
    folder = Path(folder)
    if not ((folder / "state.json").is_file() and (folder / "state.safetensors").is_file()):
        return False
    if fingerprint is None:
        return True
    try:
        return json.loads((folder / "state.json").read_text())["extra"].get("fingerprint") == fingerprint
    except (OSError, ValueError, KeyError):
        return False
