"""Ablation variants as workflow objects: where each stage of a (variant, subject) lives.

A variant (config `variants.<name>`) overlays stage settings last (see `settings.stage_dict`).
A stage whose own settings and every upstream stage's are the same under the variant as by
default is not run again: its output path is the default one (`controlbooth/<subject>`), shared
by every variant that leaves it alone; otherwise the variant's own copy runs under
`variants/<variant>/<folder>/<subject>`. Preprocessing and the synthetic album are never
changed by a variant (`settings.VARIANT_STAGES`), so they are always shared.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from pfavatar import settings


@dataclass(frozen=True)
class StageNode:
    folder: str  # output folder under results/ (and under variants/<variant>/)
    sections: tuple[str, ...]  # config it reads: "stage" or "stage.key.key" (a sub-section)
    upstream: tuple[str, ...]  # the variant-routable stages it reads outputs of


# The per-subject stages downstream of preprocessing, in workflow order.
STAGES: dict[str, StageNode] = {
    "controlbooth": StageNode("controlbooth", ("controlbooth", "diffusion", "priors", "body"), ()),
    "bodyfit": StageNode("bodyfit", ("boothavatar.album.fit", "body"), ()),
    "boothavatar": StageNode("boothavatar", ("boothavatar", "nerf", "body", "diffusion"), ("controlbooth", "bodyfit")),
    "render": StageNode("avatar", ("render", "nerf", "body"), ("boothavatar", "bodyfit", "controlbooth")),
    "evaluate_samples": StageNode("evaluate/samples", ("evaluate", "controlbooth", "diffusion", "body"), ("controlbooth",)),
    "evaluate_avatar": StageNode("evaluate/avatar", ("evaluate", "body"), ("render",)),
}


def _section(config: dict, dotted: str, subject: str, variant: str | None):
    stage, *keys = dotted.split(".")
    value = settings.stage_dict(config, stage, subject, variant)
    for key in keys:
        value = (value or {}).get(key)
    return value


def stage_key(config: dict, stage: str, subject: str, variant: str | None) -> str:
    """Everything that determines `stage`'s output: its settings and its upstream stages' keys."""
    node = STAGES[stage]
    key = {
        "sections": {s: _section(config, s, subject, variant) for s in node.sections},
        "upstream": {u: stage_key(config, u, subject, variant) for u in node.upstream},
    }
    return json.dumps(key, sort_keys=True)


def is_shared(config: dict, stage: str, subject: str, variant: str | None) -> bool:
    return variant is None or stage_key(config, stage, subject, variant) == stage_key(config, stage, subject, None)


def stage_path(config: dict, stage: str, subject: str, variant: str | None) -> str:
    """Output path (relative to results/) of `stage` for the subject under the variant."""
    folder = STAGES[stage].folder
    if is_shared(config, stage, subject, variant):
        return f"{folder}/{subject}"
    return f"variants/{variant}/{folder}/{subject}"


def plan(config: dict, subjects: tuple[str, ...], variants: tuple[str, ...]) -> dict:
    """{variant: {subject: {stage: path}}} and the stage-run counts with and without sharing."""
    routes = {v: {s: {st: stage_path(config, st, s, v) for st in STAGES} for s in subjects} for v in variants}
    distinct = {p for v in routes.values() for s in v.values() for p in s.values()}
    return {"routes": routes, "stage_runs_shared": len(distinct),
            "stage_runs_unshared": len(variants) * len(subjects) * len(STAGES)}
