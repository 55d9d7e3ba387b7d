"""The JSON schema is generated from the dataclasses, is current, and agrees with from_dict on bounds."""

import copy

import pytest
from snakemake.exceptions import WorkflowError
from snakemake.utils import validate

from pfavatar import config_schema, workflow_config
from pfavatar.workflow_config import load_yaml
from pfavatar.errors import ConfigError
from support import ROOT

SCHEMA = ROOT / config_schema.SCHEMA_PATH


@pytest.fixture(scope="module")
def config():
    return load_yaml(ROOT / "config" / "config.yaml")


def test_committed_schema_is_current():
    assert SCHEMA.read_text() == config_schema.schema_text(), f"{SCHEMA} is stale: regenerate it with {config_schema.REGENERATE}"


def test_snakemake_validate_accepts_the_config(config):
    data = copy.deepcopy(config)
    validate(data, str(SCHEMA), set_default=False)
    assert data == config


@pytest.mark.parametrize("edit", [
    lambda c: c["boothavatar"]["train"].update(steps=-5),
    lambda c: c["boothavatar"]["train"].update(stepz=5),
    lambda c: c["profiles"]["demo"]["boothavatar"]["train"].update(steps=0),
    lambda c: c["profiles"].update(unused={"pose": {"min_visibility": 1.5}}),  # no subject uses it
    lambda c: c["subjects"]["demo"].setdefault("overrides", {}).update(segment={"backend": "grabcut"}),
    lambda c: c["boothavatar"]["sds"].update(t_max={"points": [[0.0, 1.2]]}),
    lambda c: c["nerf"]["render"].update(export_background=[1.0, 1.0]),
    lambda c: c.update(renders={}),
])
def test_snakemake_validate_rejects(config, edit):
    data = copy.deepcopy(config)
    edit(data)
    with pytest.raises(WorkflowError):
        validate(data, str(SCHEMA), set_default=False)


@pytest.mark.parametrize("stage, section, message", [
    ("boothavatar", {"train": {"steps": -5}}, "boothavatar.train.steps: -5 is below the minimum 1"),
    ("boothavatar", {"train": {"lr": 0}}, "boothavatar.train.lr: 0.0 must be greater than 0"),
    ("boothavatar", {"train": {"lr": {"points": [[0, 0.1], [0.5, -1]]}}},
     r"boothavatar.train.lr.points\[1\]\[1\]: -1.0 must be greater than 0"),
    ("boothavatar", {"camera": {"face": {"probability": 1.5}}},
     "boothavatar.camera.face.probability: 1.5 is above the maximum 1"),
    ("segment", {"threshold": 1}, "segment.threshold: 1.0 must be less than 1"),
    ("nerf", {"render": {"export_background": [1, 2, 1]}}, r"nerf.render.export_background\[1\]: 2.0 is above the maximum 1"),
    ("synth", {"shape": {"age": -0.5}}, "synth.shape.age: -0.5 is below the minimum 0"),
])
def test_from_dict_names_key_value_and_bound(stage, section, message):
    with pytest.raises(ConfigError, match=message):
        workflow_config.stage_config({stage: section}, stage)


def _numbers(node, path=""):
    """(path, schema) of every number or integer in a schema tree."""
    if isinstance(node, dict):
        if node.get("type") in ("number", "integer"):
            yield path, node
        for key, value in node.items():
            yield from _numbers(value, f"{path}/{key}")
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _numbers(value, f"{path}/{i}")


def test_every_numeric_option_is_bounded():
    bounded = {"minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"}
    loose = [path for path, node in _numbers(config_schema.config_schema()) if not bounded & set(node)]
    assert not loose, f"numeric options without bounds (declare them on the field type): {loose}"


def test_schema_describes_options_from_their_comments():
    train = config_schema.config_schema()["$defs"]["TrainConfig"]["properties"]["steps"]
    assert train == {"description": "optimizer steps", "type": "integer", "minimum": 1, "default": 3000}
    assert "default" not in config_schema.config_schema()["$defs"]["TrainConfigPartial"]["properties"]["steps"]
