"""Field checkpoints: tensors in safetensors, configs in a JSON sidecar; no training state needed.

`save_field("x/field.safetensors", field, occupancy)` writes `x/field.safetensors` and
`x/field.json`; `load_field` rebuilds the field (and occupancy grid, if saved) from them alone.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from pfavatar.config import from_dict, to_dict
from pfavatar.errors import ConfigError, InputError
from pfavatar.io.atomic import atomic_path, write_json
from pfavatar.nerf.config import FieldConfig, OccupancyConfig
from pfavatar.nerf.field import AvatarField
from pfavatar.nerf.occupancy import OccupancyGrid

FORMAT = "pfavatar-nerf"
VERSION = 1


def sidecar(path: str | Path) -> Path:
    return Path(path).with_suffix(".json")


def save_field(path: str | Path, field: AvatarField, occupancy: OccupancyGrid | None = None, extra: dict | None = None) -> None:
    """Write the field (+ occupancy grid) tensors and their configs; both files atomically."""
    tensors = {f"field.{k}": v.detach().float().cpu().contiguous() for k, v in field.state_dict().items()}
    meta = {"format": FORMAT, "version": VERSION, "field": to_dict(field.cfg), "occupancy": None, "extra": extra or {}}
    if occupancy is not None:
        for k, v in occupancy.state_dict().items():
            tensors[f"occupancy.{k}"] = v.detach().cpu().contiguous()
        meta["occupancy"] = to_dict(occupancy.cfg)
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata={"format": FORMAT})
    write_json(sidecar(path), meta)


def load_field(path: str | Path, device: str | torch.device = "cpu") -> tuple[AvatarField, OccupancyGrid | None]:
    """Rebuild (field, occupancy or None) from `save_field`'s two files."""
    path, meta_path = Path(path), sidecar(path)
    for p in (path, meta_path):
        if not p.is_file():
            raise InputError(f"{p}: NeRF checkpoint file not found")
    try:
        meta = json.loads(meta_path.read_text())
        tensors = load_file(str(path))
    except (OSError, ValueError, SafetensorError) as exc:
        raise InputError(f"{path}: not a readable NeRF checkpoint ({exc})") from None
    if meta.get("format") != FORMAT:
        raise InputError(f"{meta_path}: not a {FORMAT} checkpoint (format {meta.get('format')!r})")
    try:
        field_cfg = from_dict(FieldConfig, meta["field"], prefix="field")
        occ_cfg = from_dict(OccupancyConfig, meta["occupancy"], prefix="occupancy") if meta.get("occupancy") else None
    except (KeyError, ConfigError) as exc:
        raise InputError(f"{meta_path}: bad NeRF checkpoint config ({exc})") from None

    def part(prefix):
        return {k[len(prefix):]: v for k, v in tensors.items() if k.startswith(prefix)}

    fstate = part("field.")
    field = AvatarField(field_cfg, bbox=(fstate["bbox_min"].tolist(), fstate["bbox_max"].tolist()))
    field.load_state_dict(fstate)
    occupancy = None
    if occ_cfg is not None:
        ostate = part("occupancy.")
        occupancy = OccupancyGrid(occ_cfg, bbox=(ostate["bbox_min"].tolist(), ostate["bbox_max"].tolist()))
        occupancy.load_state_dict(ostate)
    return field.to(device), (occupancy.to(device) if occupancy is not None else None)
