"""The workflow's input and param functions, as plain package code (pfavatar.inputs, pfavatar.tracking):
no Snakemake needed."""

import json

import pytest

from pfavatar.errors import ConfigError, InputError
from pfavatar.inputs import Inputs, video_args
from pfavatar.workflow_config import load_yaml
from pfavatar.tracking import Tracker, only_edit
from support import ROOT

CONFIG = load_yaml(ROOT / "config" / "config.yaml")


@pytest.fixture
def repo(tmp_path):
    """A repository root with a data folder, results under it."""
    (tmp_path / "data").mkdir()
    return tmp_path


def test_prior_sets_cover_every_subject_and_variant(repo):
    inputs = Inputs(CONFIG, repo, repo / "results")
    demo = inputs.prior_set("demo")
    assert inputs.prior_subject(demo) == ("demo", None)
    assert inputs.prior_set("demo", "dreambooth") != demo  # class-prompt priors: another set
    assert inputs.prior_subject(inputs.prior_set("demo", "dreambooth"))[1] == "dreambooth"
    assert inputs.prior_pose_maps(demo).startswith("prior_poses/")
    with pytest.raises(InputError, match="priors/woman_0123456789: this prior set belongs to no subject"):
        inputs.prior_subject("woman_0123456789")


def test_albums_synthetic_or_own_and_their_state(repo):
    album = repo / "data" / "alice" / "images"
    album.mkdir(parents=True)
    inputs = Inputs(CONFIG, repo, repo / "results")
    assert inputs.synth_name("demo") == "demo" and inputs.synth_album("demo") == ["data/synth/demo"]
    assert inputs.album_state("demo") == "album: synthetic"
    assert inputs.album("alice") == album.resolve() and inputs.synth_album("alice") == []
    assert "alice" in inputs.album_folders()
    before = inputs.album_state("alice")
    (album / "a.png").write_bytes(b"x")
    assert inputs.album_state("alice") != before
    with pytest.raises(InputError, match="bob: no album folder"):
        inputs.album("bob")


def test_motions_and_videos(repo):
    inputs = Inputs(CONFIG, repo, repo / "results")
    assert inputs.motion_file("demo", "walk") == []
    shared = repo / "data" / "motions" / "dance.bvh"
    own = repo / "data" / "demo" / "motions" / "dance.npz"
    shared.parent.mkdir(parents=True)
    shared.write_text("")
    assert inputs.motion_file("demo", "dance") == [str(shared)]
    own.parent.mkdir(parents=True)
    own.write_text("")
    assert inputs.motion_file("demo", "dance") == [str(own)]  # the subject's own first
    with pytest.raises(InputError, match="motion 'jump'"):
        inputs.motion_file("demo", "jump")
    assert inputs.reenact_video("demo", "walk") == ["data/synth_video/demo/walk"]
    assert video_args("data/synth_video/demo/walk") == "--video data/synth_video/demo/walk/video.mp4 --truth data/synth_video/demo/walk/truth.json"
    assert video_args("/x/clip.mp4") == "--video /x/clip.mp4"
    with pytest.raises(InputError, match="reenact: no data/alice/videos/clip"):
        (repo / "data" / "alice" / "images").mkdir(parents=True)
        inputs.reenact_video("alice", "clip")


def test_bench_and_table_sets(repo):
    inputs = Inputs(CONFIG, repo, repo / "results")
    routes = inputs.bench_routes("synth5")
    assert set(routes) == {"blind", "height", "gt_body"} and set(routes["height"]) == set(inputs.bench_subjects("synth5"))
    assert routes["height"]["synth5_a"]["bodyfit"] == "variants/height/bodyfit/synth5_a"
    assert routes["height"]["synth5_a"]["controlbooth"] == "controlbooth/synth5_a"
    assert "avatar/synth5_a" in inputs.bench_inputs("synth5")
    assert inputs.table_subjects("demo") == ("demo",)
    with pytest.raises(InputError, match="tables/nope: neither a set"):
        inputs.table_subjects("nope")
    with pytest.raises(InputError, match="bench/nope: no such set"):
        inputs.bench_subjects("nope")


def test_tracker_hands_and_tracks_what_the_row_says(repo):
    config = {**CONFIG, "subjects": {**CONFIG["subjects"], "demo": {**CONFIG["subjects"]["demo"],
                                                                   "overrides": {"body": {"shape": {"height": 0.6}}}}}}
    tracker = Tracker(config, repo, repo / "results")
    who = ("demo", None)
    assert tracker.handed("controlbooth", "body", who)[1].get("shape") == {}  # ControlBooth reads the body as written
    assert tracker.handed("bodyfit", "body", who)[1]["shape"] == {"height": 0.6}  # the fit, per subject
    with pytest.raises(ConfigError, match="rule bodyfit: section 'nerf' is not in its row"):
        tracker.handed("bodyfit", "nerf", who)
    tracked = tracker.digests("boothavatar", who)
    assert [t.split(":")[0] for t in tracked.split()] == ["boothavatar", "nerf", "body", "diffusion"]
    key = tracked.split()[0].split(":")[1]
    assert json.loads((repo / "results" / "work" / "configs" / "boothavatar" / f"{key}.json").read_text())["train"]["steps"] == 125
    edited = tracker.section("boothavatar", who)
    edited["sds"] = {**edited.get("sds", {}), "guidance_scale": 5.0}
    assert tracker.changes("boothavatar", edited, [tracked]) == "boothavatar.sds.guidance_scale: 7.5 -> 5.0"
    assert tracker.changes("boothavatar", tracker.section("boothavatar", who), [tracked]) is None


def test_try_on_tracks_only_its_edit(repo):
    tracker = Tracker(CONFIG, repo, repo / "results")
    _, section = tracker.handed("tryon", None, ("demo", None), only_edit("jeans"))
    assert list(section["edits"]) == ["jeans"]
    assert tracker.digests("tryon", ("demo", None), only_edit("jeans")) != tracker.digests("tryon", ("demo", None), only_edit("blonde"))
    with pytest.raises(InputError, match="tryon.edits: no edit 'hat'"):
        tracker.handed("tryon", None, ("demo", None), only_edit("hat"))
