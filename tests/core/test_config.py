import dataclasses
from dataclasses import dataclass
from typing import Literal

import pytest

from pfavatar import workflow_config
from pfavatar.config import from_dict, to_dict
from pfavatar.names import check_subject_name
from pfavatar.errors import ConfigError
from pfavatar.sections import SECTIONS, section_class
from pfavatar.workflow_config import load_yaml
from support import ROOT


@dataclass(frozen=True)
class Inner:
    n: int = 1


@dataclass(frozen=True)
class Outer:
    x: float = 0.5
    mode: Literal["a", "b"] = "a"
    sizes: tuple[int, ...] = (64, 128)
    inner: Inner = Inner()


def test_strict_loading_names_key_and_value():
    assert from_dict(Outer, {"x": 1, "sizes": [1, 2], "inner": {"n": 3}}) == Outer(1.0, "a", (1, 2), Inner(3))
    with pytest.raises(ConfigError, match=r"unknown config key s\.y \(value 2\)"):
        from_dict(Outer, {"y": 2}, prefix="s")
    with pytest.raises(ConfigError, match=r"s\.mode: 'c' is not one of"):
        from_dict(Outer, {"mode": "c"}, prefix="s")
    with pytest.raises(ConfigError, match=r"s\.inner\.n: expected an integer, got 'x'"):
        from_dict(Outer, {"inner": {"n": "x"}}, prefix="s")
    with pytest.raises(ConfigError, match=r"s\.sizes\[1\]: expected an integer"):
        from_dict(Outer, {"sizes": [1, 2.5]}, prefix="s")


@pytest.mark.parametrize("name", ["demo", "alice_2", "Bob-x"])
def test_safe_subject_names(name):
    assert check_subject_name(name) == name


@pytest.mark.parametrize("name", ["../x", "a b", "", "1abc", "a/b", "x" * 65, "é"])
def test_unsafe_subject_names(name):
    with pytest.raises(ConfigError, match="not a safe identifier"):
        check_subject_name(name)


def test_config_yaml_documents_every_option_with_its_default():
    """Each stage section lists every field of its dataclass, at the dataclass default, with a comment."""
    config = load_yaml(ROOT / "config" / "config.yaml")
    workflow_config.validate(config)
    text = (ROOT / "config" / "config.yaml").read_text()
    for stage in SECTIONS:
        cls = section_class(stage)
        section = config.get(stage) or {}
        fields = {f.name for f in dataclasses.fields(cls)}
        assert set(section) == fields, f"{stage}: config.yaml lacks {sorted(fields - set(section))}"
        defaults = to_dict(cls())
        assert to_dict(from_dict(cls, section)) == defaults, f"{stage}: config.yaml values differ from defaults"
    section = None
    for line in text.splitlines():
        if line and not line[0].isspace() and not line.startswith("#"):
            section = line.split(":")[0]
        elif section in SECTIONS and line.startswith("  ") and not line.startswith("   "):
            key = line.split("#")[0].strip()
            if key and not key.endswith(":"):
                assert "#" in line, f"undocumented option in {section}: {line!r}"


def test_profile_and_subject_overrides_merge_in_order():
    config = {
        "pose": {"min_visibility": 0.5, "hands": True},
        "profiles": {"fast": {"pose": {"hands": False, "min_visibility": 0.4}}},
        "subjects": {"s": {"profile": "fast", "overrides": {"pose": {"min_visibility": 0.7}}}},
    }
    cfg = workflow_config.stage_config(config, "pose", "s")
    assert cfg.hands is False and cfg.min_visibility == 0.7
    with pytest.raises(ConfigError, match="unknown profile"):
        workflow_config.subject_config({"subjects": {"s": {"profile": "nope"}}}, "s")
    with pytest.raises(ConfigError, match="overrides.posee: unknown section"):
        workflow_config.subject_config({"subjects": {"s": {"overrides": {"posee": {}}}}}, "s")


def test_bench_sets_are_checked():
    config = {"subjects": {"s": {}}, "bench": {"sets": {"b": ["s"]}}}
    workflow_config.validate(config)
    assert workflow_config.bench_config(config).sets == {"b": ("s",)}
    for sets, message in (({"b": ["t"]}, r"bench.sets.b: 't' is not under subjects:"),
                          ({"b": []}, "bench.sets.b: lists no subject"),
                          ({"b": ["s", "s"]}, "bench.sets.b: lists a subject twice"),
                          ({"../b": ["s"]}, "set name '../b' is not a safe identifier")):
        with pytest.raises(ConfigError, match=message):
            workflow_config.validate({**config, "bench": {"sets": sets}})
    with pytest.raises(ConfigError, match="unknown config key bench.set"):
        workflow_config.validate({**config, "bench": {"set": {}}})


def test_config_changes_name_each_changed_key():
    from pfavatar.tracking import config_changes

    old = {"sds": {"guidance_scale": 7.5}, "train": {"steps": 10}}
    new = {"sds": {"guidance_scale": 5.0}, "train": {"steps": 10, "seed": 0}}  # seed 0 is the default
    assert config_changes("boothavatar", old, new) == ["boothavatar.sds.guidance_scale: 7.5 -> 5.0"]
    assert config_changes("body", {}, {"shape": {"height": 0.6}}) == ["body.shape.height: '(unset)' -> 0.6"]


def test_conda_env_pins_match_the_setup():
    """envs/pfavatar.yaml (the rules' conda env) installs exactly what `make setup` does."""
    import yaml

    from support import ROOT

    env = yaml.safe_load((ROOT / "envs" / "pfavatar.yaml").read_text())
    pip = next(d["pip"] for d in env["dependencies"] if isinstance(d, dict))
    reqs = [l.strip() for l in (ROOT / "envs" / "requirements.txt").read_text().splitlines() if l.strip() and not l.startswith("#")]
    assert sorted(pip) == sorted(["torch==2.13.0", *reqs])
    hook = (ROOT / "envs" / "pfavatar.post-deploy.sh").read_text()
    nodeps = [l for l in (ROOT / "envs" / "requirements-nodeps.txt").read_text().splitlines() if l and not l.startswith("#")]
    assert all(f"--no-deps {pkg}" in hook for pkg in nodeps)


def test_album_path_substitutes_results_and_defaults_to_the_data_folder(tmp_path):
    from pfavatar.workflow_config import album_path

    root = tmp_path / "repo"
    cfg = {"paths": {"results": "out/res", "data": "photos"},
           "subjects": {"syn": {"album": "{results}/data/synth/syn/images"}, "own": {}}}
    assert album_path(cfg, "syn", root) == (root / "out/res/data/synth/syn/images").resolve()
    assert album_path(cfg, "own", root) == (root / "photos/own/images").resolve()
    assert album_path(cfg, "unlisted", root) == (root / "photos/unlisted/images").resolve()
    cfg["paths"]["results"] = str(tmp_path / "abs")
    assert album_path(cfg, "syn", root) == (tmp_path / "abs/data/synth/syn/images").resolve()


def test_height_lands_in_bodyfit_and_reenact_fits_over_bodyfit():
    config = {"bodyfit": {"pose_iters": 40}, "reenact": {"fit": {"fit_shape": False}},
              "subjects": {"s": {"height_m": 1.71}}, "variants": {"v": {"bodyfit": {"given": "stature"}}}}
    assert workflow_config.stage_config(config, "bodyfit", "s").height_m == 1.71
    assert workflow_config.stage_config(config, "bodyfit").height_m == 0.0
    fit = workflow_config.stage_config(config, "reenact", "s").fit
    assert (fit.pose_iters, fit.fit_shape, fit.height_m) == (40, False, 1.71)  # bodyfit's keys, reenact's on top
    assert workflow_config.stage_config(config, "bodyfit", "s", "v").given == "stature"
    with pytest.raises(ConfigError, match="a variant may change only bodyfit, "):
        workflow_config.variant_overlay({"variants": {"v": {"reenact": {}}}}, "v")
