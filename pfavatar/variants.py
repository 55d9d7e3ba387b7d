"""Ablation variants as workflow objects: where each stage of a (variant, subject) lives.

A variant (config `variants.<name>`) overlays section settings last (see `workflow_config.stage_dict`).
A stage whose own sections and every upstream stage's are the same under the variant as by
default is not run again: its output path is the default one (`controlbooth/<subject>`), shared
by every variant that leaves it alone; otherwise the variant's own copy runs under
`variants/<variant>/<folder>/<subject>`. What each stage reads and where it comes from is its
row of the stage table (`pfavatar.stages`); a variant may change only `workflow_config.VARIANT_SECTIONS`,
so preprocessing and the synthetic album are always shared.
"""

from __future__ import annotations

import json

from pfavatar import workflow_config
from pfavatar.stages import GLOBAL, STAGES, VARIANT_STAGES


def stage_key(config: dict, stage: str, subject: str, variant: str | None, _memo: dict | None = None) -> str:
    """Everything that determines `stage`'s output: the sections its row reads (at their scope) and
    its upstream stages' keys."""
    memo = {} if _memo is None else _memo
    if stage not in memo:
        row = STAGES[stage]
        who = (subject, variant)
        memo[stage] = json.dumps({
            "sections": {s: workflow_config.stage_dict(config, s, *((None,) if scope == GLOBAL else who))
                         for s, scope in row.reads.items()},
            "upstream": {u: stage_key(config, u, subject, variant, memo) for u in row.upstream},
        }, sort_keys=True)
    return memo[stage]


def is_shared(config: dict, stage: str, subject: str, variant: str | None) -> bool:
    return variant is None or stage_key(config, stage, subject, variant) == stage_key(config, stage, subject, None)


def stage_path(config: dict, stage: str, subject: str, variant: str | None) -> str:
    """Output path (relative to results/) of a variant stage for the subject under the variant."""
    if stage not in VARIANT_STAGES:
        raise KeyError(f"{stage} has no variant copy; variant stages: {', '.join(VARIANT_STAGES)}")
    folder = STAGES[stage].folder
    if is_shared(config, stage, subject, variant):
        return f"{folder}/{subject}"
    return f"variants/{variant}/{folder}/{subject}"


def routes(config: dict, subject: str, variant: str | None) -> dict[str, str]:
    """{stage: output path} of every variant stage of a subject under the variant."""
    return {st: stage_path(config, st, subject, variant) for st in VARIANT_STAGES}


def plan(config: dict, subjects: tuple[str, ...], variants: tuple[str, ...]) -> dict:
    """{variant: {subject: {stage: path}}} and the stage-run counts with and without sharing."""
    table = {v: {s: routes(config, s, v) for s in subjects} for v in variants}
    distinct = {p for v in table.values() for s in v.values() for p in s.values()}
    return {"routes": table, "stage_runs_shared": len(distinct),
            "stage_runs_unshared": len(variants) * len(subjects) * len(VARIANT_STAGES)}
