"""prep/<subject> through the real Snakemake workflow, on a mixed album of good and bad files."""

import hashlib
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from support import planned_jobs, run_snakemake


def album_digest(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def mixed(tmp_path_factory, astronaut):
    root = tmp_path_factory.mktemp("mixed")
    album = root / "data" / "mixed" / "images"
    album.mkdir(parents=True)
    bgr = astronaut[:, :, ::-1]
    cv2.imwrite(str(album / "photo1.jpg"), bgr)
    cv2.imwrite(str(album / "photo2.png"), bgr[:, ::-1])
    cv2.imwrite(str(album / "photo3.jpg"), cv2.resize(bgr[:400], (900, 700)))
    good = (album / "photo1.jpg").read_bytes()
    (album / "zero.jpg").write_bytes(b"")
    (album / "truncated.jpg").write_bytes(good[: len(good) // 3])
    (album / "notes.txt").write_text("not an image")
    cv2.imwrite(str(album / "tiny.png"), bgr[:60, :60])
    cv2.imwrite(str(album / "wall.jpg"), np.full((400, 300, 3), 190, np.uint8))
    cv2.imwrite(str(album / "two_people.jpg"), np.hstack([bgr, bgr]))
    (album / ".hidden").mkdir()
    cv2.imwrite(str(album / ".hidden" / "skip.jpg"), bgr)
    (root / "data" / "mixed" / "captions.yaml").write_text("photo2: a photo of sks woman in an orange suit, custom\n")
    cfg = root / "subject.yaml"
    cfg.write_text(f"subjects:\n  mixed:\n    album: {album}\n    class_word: woman\n    attributes: [orange spacesuit]\n")
    before = album_digest(album)
    results = root / "results"
    run_snakemake(results, ["prep/mixed"], configfiles=(cfg,))
    return {"root": root, "album": album, "cfg": cfg, "results": results, "before": before}


def test_outputs_and_report(mixed):
    prep = mixed["results"] / "prep" / "mixed"
    report = json.loads((prep / "report.json").read_text())
    reasons = {f: r["reason"] for f, r in report["rejected"].items()}
    assert set(reasons) == {"zero.jpg", "truncated.jpg", "notes.txt", "tiny.png", "wall.jpg", "two_people.jpg"}
    assert "empty" in reasons["zero.jpg"] and "truncated" in reasons["truncated.jpg"]
    assert "not a readable image" in reasons["notes.txt"] and "too small" in reasons["tiny.png"]
    assert "no person" in reasons["wall.jpg"] and "several people" in reasons["two_people.jpg"]
    assert report["usable_photos"] == 3
    text = (prep / "report.txt").read_text()
    assert all(f in text for f in reasons)
    samples = json.loads((prep / "samples.json").read_text())["samples"]
    kinds = [s["kind"] for s in samples]
    assert kinds.count("photo") == 3 and kinds.count("head") >= 2
    for s in samples:
        for key in ("image", "mask", "rgba", "pose_map", "keypoints"):
            assert (mixed["results"] / s[key]).is_file(), s[key]
        assert s["caption"].startswith("a photo of sks woman")
    captions = {s["id"]: s["caption"] for s in samples}
    assert captions["photo2"] == "a photo of sks woman in an orange suit, custom"
    assert "orange spacesuit" in captions["photo1"] and "front view" in captions["photo1"]
    sheet = cv2.imread(str(prep / "contact_sheet.png"))
    assert sheet is not None and sheet.shape[0] == 192 * len(samples)


def test_album_untouched(mixed):
    assert album_digest(mixed["album"]) == mixed["before"]


def test_pose_config_edit_reruns_pose_and_dependents_only(mixed):
    untouched = run_snakemake(mixed["results"], ["prep/mixed"], flags=("-n",), configfiles=(mixed["cfg"],))
    assert planned_jobs(untouched.stdout + untouched.stderr) == set()
    edit = mixed["root"] / "edit.yaml"
    edit.write_text("pose:\n  min_visibility: 0.6\n")
    proc = run_snakemake(mixed["results"], ["prep/mixed"], flags=("-n",), configfiles=(mixed["cfg"], edit))
    assert planned_jobs(proc.stdout + proc.stderr) == {"pose", "crops", "captions", "prep"}


def test_too_few_images_stops_with_clear_message(tmp_path, astronaut):
    album = tmp_path / "album"
    album.mkdir()
    cv2.imwrite(str(album / "only.jpg"), astronaut[:, :, ::-1])
    (album / "bad.jpg").write_bytes(b"")
    cfg = tmp_path / "subject.yaml"
    cfg.write_text(f"subjects:\n  few:\n    album: {album}\n")
    proc = run_snakemake(tmp_path / "results", ["prep/few"], configfiles=(cfg,), check=False)
    assert proc.returncode != 0
    log = (tmp_path / "results" / "logs" / "ingest" / "few.log").read_text()
    assert "only 1 usable photo(s) remain, at least 3 needed" in log and "bad.jpg: empty file" in log
    assert not (tmp_path / "results" / "ingest" / "few").exists()


def test_bad_config_value_is_named(tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("pose:\n  min_visibility: high\n")
    proc = run_snakemake(tmp_path / "results", ["prep/demo"], flags=("-n",), configfiles=(cfg,), check=False)
    assert proc.returncode != 0
    assert "pose.min_visibility: expected a number, got 'high'" in proc.stdout + proc.stderr


def test_unsafe_subject_name_refused(tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("subjects:\n  '../etc':\n    album: /tmp\n")
    proc = run_snakemake(tmp_path / "results", ["prep/demo"], flags=("-n",), configfiles=(cfg,), check=False)
    assert proc.returncode != 0 and "is not a safe identifier" in proc.stdout + proc.stderr


def test_dry_run_of_the_demo_avatar_lists_the_whole_chain(tmp_path):
    proc = run_snakemake(tmp_path / "results", ["avatar/demo"], flags=("-n",))
    assert planned_jobs(proc.stdout + proc.stderr) == {
        "synth", "ingest", "segment", "pose", "crops", "captions", "prep", "prior_poses", "priors",
        "controlbooth", "bodyfit", "boothavatar", "avatar",
    }
