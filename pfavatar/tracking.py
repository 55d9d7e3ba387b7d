"""What a rule is handed and what it tracks, from its row of the stage table.

A rule hands its entry point the resolved config of each section its row reads (as JSON on the
command line: untracked, Snakemake cannot represent it) and tracks one short digest per section
("section:digest ..."), so an edit reruns exactly the rules that read it. Each resolved config
is recorded under results/work/configs/<section>/<digest>.json, so a later run can name the keys
whose edit makes an output rerun (Snakemake itself shows only the digests).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pfavatar import workflow_config
from pfavatar.config import config_hash, from_dict, to_dict
from pfavatar.errors import ConfigError, InputError
from pfavatar.sections import section_class
from pfavatar.stages import GLOBAL, STAGES

Who = tuple[str, str | None] | None  # (subject, variant), or None: the sections as written

# Config keys that name files or folders relative to the repository root. The rules run inside
# results/, so the workflow hands them to the stages as absolute paths.
PATH_KEYS: dict[str, tuple[str, ...]] = {
    "diffusion": ("base_model", "controlnet"),
    "body": ("smplx_path",),
    "segment": ("sam_path",),
    "captions": ("model",),
    "evaluate": ("clip_path", "dino_path", "lpips_path"),
}


class StageJSON(str):
    """A section's resolved config as JSON for the command line. Snakemake cannot represent this
    type, so it does not track it: the short digest is tracked instead."""


def anchored(section: str, raw: dict, root: Path) -> dict:
    """`raw` with its repository-relative paths made absolute (hub ids and "tiny" stay as they are)."""
    out = dict(raw)
    for key in PATH_KEYS.get(section, ()):
        value = out.get(key)
        if isinstance(value, str) and value and not Path(value).expanduser().is_absolute() and (root / value).exists():
            out[key] = str((root / value).resolve())
    return out


def digest(resolved: Any) -> str:
    """A short, stable digest of a resolved config: what the workflow tracks, so a rerun reason
    stays one line."""
    return config_hash(resolved)[:10]


def flatten(tree: Any, prefix: str) -> dict[str, Any]:
    """Nested mappings -> {"a.b.c": leaf}; lists are leaves, empty mappings have no keys."""
    if not isinstance(tree, dict):
        return {prefix: tree}
    out: dict[str, Any] = {}
    for key, value in tree.items():
        out.update(flatten(value, f"{prefix}.{key}"))
    return out


def config_changes(section: str, old: dict, new: dict) -> list[str]:
    """What changed between two resolved configs of `section`, one "key: old -> new" per key.
    Both are typed first, so a default written out explicitly is no change."""
    def typed(raw: dict) -> dict:
        try:
            return to_dict(from_dict(section_class(section), raw, prefix=section))
        except ConfigError:  # a record from an older schema: compare it as written
            return raw

    before, after = flatten(typed(old), section), flatten(typed(new), section)
    return [
        f"{key}: {before.get(key, '(unset)')!r} -> {after.get(key, '(unset)')!r}"
        for key in sorted(set(before) | set(after))
        if before.get(key) != after.get(key)
    ]


Refine = Callable[[dict], dict]  # narrows a rule's own section (e.g. try-on: the one edit it makes)


class Tracker:
    """The sections of the workflow's config as its rules see them (paths anchored at `root`)."""

    def __init__(self, config: dict, root: Path, results: Path):
        self.config, self.root, self.results = config, Path(root), Path(results)

    def section(self, name: str, who: Who) -> dict:
        """`name` resolved for `who` (defaults <- profile <- subject <- variant), paths absolute."""
        return anchored(name, workflow_config.stage_dict(self.config, name, *(who or ())), self.root)

    def handed(self, stage: str, section: str | None, who: Who, refine: Refine | None = None) -> tuple[str, dict]:
        """(section, its resolved config) of what `stage` hands its entry point: its own section when
        `section` is None, at the scope its row gives it."""
        row = STAGES[stage]
        name = section or row.config
        if name not in row.reads:
            raise ConfigError(f"rule {stage}: section {name!r} is not in its row of the stage table (pfavatar.stages)")
        raw = self.section(name, None if row.reads[name] == GLOBAL else who)
        return name, (refine(raw) if refine and name == row.config else raw)

    def digests(self, stage: str, who: Who, refine: Refine | None = None) -> str:
        """The tracked param of `stage`: "section:digest ..." over its row, each config recorded."""
        return " ".join(f"{name}:{self.record(name, self.handed(stage, name, who, refine)[1])}"
                        for name in STAGES[stage].reads)

    def _record_path(self, section: str, key: str) -> Path:
        return self.results / "work" / "configs" / section / f"{key}.json"

    def record(self, section: str, raw: dict) -> str:
        """Keep the resolved config by digest, so a later rerun can say which keys changed."""
        key = digest(raw)
        path = self._record_path(section, key)
        if not path.is_file():
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(raw, sort_keys=True))
        return key

    def changes(self, section: str, raw: dict, recorded: list[str]) -> str | None:
        """What changed in `section` since the recorded params of an output (None: nothing, or no record)."""
        old = [tok.split(":", 1)[1] for value in recorded for tok in value.strip("'\"").split() if tok.startswith(f"{section}:")]
        if not old or old[0] == digest(raw):
            return None
        before = self._record_path(section, old[0])
        if not before.is_file():
            return "settings changed (the previous ones were not recorded)"
        changed = config_changes(section, json.loads(before.read_text()), raw)
        return "; ".join(changed) if changed else "no key (only how it is written)"


def only_edit(edit: str) -> Refine:
    """The `tryon` section with only this edit: adding or changing another edit reruns nothing."""
    def refine(section: dict) -> dict:
        edits = section.get("edits") or {}
        if edit not in edits:
            raise InputError(f"tryon.edits: no edit {edit!r} (known: {', '.join(sorted(edits)) or 'none'})")
        return {**section, "edits": {edit: edits[edit]}}
    return refine
