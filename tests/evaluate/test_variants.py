"""Ablation variants: overlays, routing of each stage to the shared default output or the
variant's own, and the workflow's plan for tables/demo (a dry run from an empty results folder)."""

import re

import pytest

from pfavatar import workflow_config
from pfavatar import variants as plan
from pfavatar.workflow_config import load_yaml
from pfavatar.errors import ConfigError
from pfavatar.stages import STAGES, VARIANT_STAGES
from support import ROOT, run_snakemake

CONFIG = load_yaml(ROOT / "config/config.yaml")
ALL = ("full", "no_head_data", "dreambooth", "vanilla_sds", "no_geo", "single_resolution", "no_album")  # the ablations
TRACKS = ("blind", "height", "gt_body", "oracle", "gt_placement", "gt_articulation")  # what the body fit is given


def test_variant_overlays_apply_last_with_per_profile_settings():
    assert workflow_config.variant_names(CONFIG) == ALL + TRACKS
    assert workflow_config.table_variants(CONFIG) == ALL + ("blind", "height", "gt_body")  # the ablations, then bench.tracks
    assert workflow_config.stage_dict(CONFIG, "boothavatar", "demo", "single_resolution")["train"]["resolution"] == 64  # demo profile
    bare = {**CONFIG, "subjects": {**CONFIG["subjects"], "plain": {"class_word": "man"}}}
    assert workflow_config.stage_dict(bare, "boothavatar", "plain", "single_resolution")["train"]["resolution"] == 512
    assert workflow_config.stage_config(CONFIG, "controlbooth", "demo", "dreambooth").pose_conditioning is False
    assert workflow_config.stage_config(CONFIG, "controlbooth", "demo").pose_conditioning is True


@pytest.mark.parametrize("overlay, message", [
    ({"crops": {"enabled": False}}, "variants.bad.crops: a variant may change only"),
    ({"profiles": {"nope": {}}}, "variants.bad.profiles.nope: unknown profile"),
    ({"boothavatar": {"geo": {"enabled": "maybe"}}}, "geo.enabled"),
])
def test_bad_variants_name_the_key(overlay, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        workflow_config.validate({**CONFIG, "variants": {"bad": overlay}, "bench": {**CONFIG["bench"], "variants": [], "tracks": []}})


def test_routes_share_what_a_variant_leaves_alone():
    routes = plan.plan(CONFIG, ("demo",), ALL)["routes"]
    assert set(routes["full"]["demo"].values()) == {f"{STAGES[n].folder}/demo" for n in VARIANT_STAGES}
    no_geo = routes["no_geo"]["demo"]
    assert no_geo["controlbooth"] == "controlbooth/demo" and no_geo["bodyfit"] == "bodyfit/demo"
    assert no_geo["evaluate_samples"] == "evaluate/samples/demo"
    assert no_geo["boothavatar"] == "variants/no_geo/boothavatar/demo" and no_geo["avatar"] == "variants/no_geo/avatar/demo"
    dreambooth = routes["dreambooth"]["demo"]
    assert dreambooth["controlbooth"] == "variants/dreambooth/controlbooth/demo"
    assert dreambooth["evaluate_samples"] == "variants/dreambooth/evaluate/samples/demo"
    assert dreambooth["bodyfit"] == "bodyfit/demo"  # the body fit reads only bodyfit and body
    counts = plan.plan(CONFIG, ("demo",), ALL)
    assert (counts["stage_runs_shared"], counts["stage_runs_unshared"]) == (3 + 1 + 7 + 7 + 3 + 7, 7 * 6)


def test_tables_demo_dry_run_shares_upstream_stages(tmp_path):
    proc = run_snakemake(tmp_path / "results", ["tables/demo"], flags=("-n",))
    stats = dict(re.findall(r"^(\w+)\s+(\d+)$", proc.stdout.split("Job stats:", 1)[1], re.M))
    stats = {k: int(v) for k, v in stats.items()}
    once = ("synth", "ingest", "segment", "pose", "crops", "captions", "prep", "bodyfit", "controlbooth", "boothavatar",
            "avatar", "evaluate_samples", "evaluate_avatar", "tables")
    assert all(stats[r] == 1 for r in once), stats
    assert stats["priors"] == 2  # the ControlNet prior set and DreamBooth's class-prompt set
    assert stats["controlbooth_variant"] == 2 and stats["evaluate_samples_variant"] == 2  # no_head_data, dreambooth
    # 6 ablations change BoothAvatar; the three tracks refit the body (the demo types its height, so
    # even blind, which forgets it, is not the default run)
    assert stats["boothavatar_variant"] == stats["avatar_variant"] == stats["evaluate_avatar_variant"] == 6 + 3
    assert stats["variant"] == 7 + 3
    assert stats["bodyfit_variant"] == 3
