"""The stage table (pfavatar.stages) against the real workflow: every rule has a row, hands its entry
point exactly the sections its row tracks, runs its row's entry point and writes its row's folder."""

import dataclasses
import json
import subprocess
import sys

import pytest

from pfavatar import stages
from pfavatar.sections import SECTIONS
from support import ROOT

# Parses the workflow (no DAG, nothing run) and prints, per rule, what its params hand and track.
DUMP = r"""
import json, sys
from pathlib import Path
from snakemake.api import SnakemakeApi
from snakemake.settings.types import ConfigSettings, OutputSettings, ResourceSettings
root, results = Path(sys.argv[1]), sys.argv[2]
with SnakemakeApi(OutputSettings(quiet={"all"})) as api:
    wf = api.workflow(ResourceSettings(), ConfigSettings(config={"paths": {"results": results}}),
                      snakefile=root / "Snakefile", workdir=root)._workflow
    rules = []
    for rule in wf.rules:
        params = [getattr(p, "__dict__", {}) for p in rule.params]
        rules.append({"name": rule.name, "shell": rule.shellcmd or "", "output": [str(o) for o in rule.output],
                      "handed": [p["handed"] for p in params if "handed" in p],
                      "tracked": [p["tracked"] for p in params if "tracked" in p]})
print("RULES" + json.dumps(rules))
"""


@pytest.fixture(scope="module")
def rules(tmp_path_factory):
    results = tmp_path_factory.mktemp("parse") / "results"
    proc = subprocess.run([sys.executable, "-c", DUMP, str(ROOT), str(results)], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.split("RULES", 1)[1])


def disagreements(rules: list[dict], table: dict[str, stages.Stage]) -> list[str]:
    """Where the workflow's rules and the stage table differ, one line each."""
    out = []
    names = {r["name"] for r in rules} - {"all"}
    for r in rules:
        if r["name"] == "all":
            continue
        name = r["name"].removesuffix("_variant")
        row = table.get(name)
        if row is None:
            out.append(f"rule {r['name']}: no row in the stage table")
            continue
        handed = {section for stage, section in r["handed"]}
        if any(stage != name for stage, _ in r["handed"]) or r["tracked"] not in ([], [name]):
            out.append(f"rule {r['name']}: its params name another stage's row: {r['handed']} {r['tracked']}")
        if handed != set(row.reads):
            out.append(f"rule {r['name']}: hands {sorted(handed)}, its row reads {sorted(row.reads)}")
        if bool(r["tracked"]) != bool(row.reads):
            out.append(f"rule {r['name']}: tracks {'no digest' if not r['tracked'] else 'a digest'}, its row reads {sorted(row.reads)}")
        if f"python -m pfavatar.entry.{row.entry} " not in r["shell"]:
            out.append(f"rule {r['name']}: does not run pfavatar.entry.{row.entry}")
        if not any(o == row.folder or o.startswith(f"{row.folder}/") or f"/{row.folder}/" in o for o in r["output"]):
            out.append(f"rule {r['name']}: writes {r['output']}, not under {row.folder}/")
        if row.variant == "copy" and f"{name}_variant" not in names:
            out.append(f"rule {name}: its row has a variant copy, the workflow has no {name}_variant")
    out += [f"stage {n}: no rule" for n in table if n not in names]
    return out


def test_every_rule_agrees_with_its_row(rules):
    assert disagreements(rules, stages.STAGES) == []


@pytest.mark.parametrize("break_row", [
    lambda t: {**t, "bodyfit": dataclasses.replace(t["bodyfit"], reads={"bodyfit": stages.SUBJECT})},  # drops body
    lambda t: {**t, "reenact": dataclasses.replace(t["reenact"], reads={**t["reenact"].reads, "diffusion": stages.SUBJECT})},
    lambda t: {k: v for k, v in t.items() if k != "prior_poses"},
    lambda t: {**t, "avatar": dataclasses.replace(t["avatar"], entry="render")},
])
def test_a_broken_row_is_caught(rules, break_row, monkeypatch):
    broken = break_row(dict(stages.STAGES))
    monkeypatch.setattr(stages, "STAGES", broken)
    assert disagreements(rules, stages.STAGES)


def test_every_row_reads_known_sections_and_scopes_are_consistent():
    for row in stages.STAGES.values():
        assert set(row.reads) <= set(SECTIONS), row.name
        if row.config:
            assert row.config_class is not None
    # ControlBooth and its evaluation read the body as written: the CPPL skeletons are shared per class
    assert stages.STAGES["controlbooth"].reads["body"] == stages.GLOBAL
    assert stages.STAGES["evaluate_samples"].reads["body"] == stages.GLOBAL
    assert "priors" in stages.upstream_closure("controlbooth")


def test_variant_sections_follow_the_table():
    assert stages.variant_sections() == ("bodyfit", "diffusion", "priors", "controlbooth", "nerf", "boothavatar", "render", "evaluate")
    # a stage copied per variant that read a section globally would take that section away from the variants
    table = {**stages.STAGES, "boothavatar": dataclasses.replace(stages.STAGES["boothavatar"], reads={
        **stages.STAGES["boothavatar"].reads, "nerf": stages.GLOBAL})}
    assert "nerf" not in stages.variant_sections(table)


def test_a_row_must_read_its_own_section():
    with pytest.raises(ValueError, match="its own section"):
        stages.Stage("x", "nerf", {"body": stages.SUBJECT})
    with pytest.raises(ValueError, match="unknown config section"):
        stages.Stage("x", None, {"nope": stages.SUBJECT})
