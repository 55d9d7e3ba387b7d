"""The paper's tables from a micro set's records (two subjects, two variants), through the
`tables` entry point: row order, means, n/a, best marks, reference rows, formats, timing."""

import csv
import io
import json

import pytest

from pfavatar.entry import tables as entry

SUBJECTS = ("a", "b")


def _identity(clip_body):
    return {"clip_i": {"body": clip_body, "head": None}, "dino": {"body": None, "head": None},
            "clip_t": {"body": 0.25, "head": None}}


def _write(path, obj):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj))


def _micro(results):
    """full: everything the default run's; no_geo: its own boothavatar/avatar/evaluate_avatar."""
    for i, s in enumerate(SUBJECTS):
        default = {"controlbooth": f"controlbooth/{s}", "bodyfit": f"bodyfit/{s}", "boothavatar": f"boothavatar/{s}",
                   "avatar": f"avatar/{s}", "evaluate_samples": f"evaluate/samples/{s}", "evaluate_avatar": f"evaluate/avatar/{s}"}
        own = {k: (f"variants/no_geo/{v}" if k in ("boothavatar", "avatar", "evaluate_avatar") else v) for k, v in default.items()}
        _write(results / "variants/full" / f"{s}.json", {"routes": default})
        _write(results / "variants/no_geo" / f"{s}.json", {"routes": own})
        _write(results / default["evaluate_samples"] / "evaluation.json",
               {"personalized": _identity(0.8 + 0.1 * i), "base": _identity(0.5), "unavailable": {"dino": "evaluate.dino_path is not set"}})
        for path, psnr in ((default["evaluate_avatar"], 20.0 + i), (own["evaluate_avatar"], 18.0 + i)):
            _write(results / path / "evaluation.json", {
                "identity": _identity(0.7), "unavailable": {"lpips": "evaluate.lpips_path is not set"},
                "image": {"puzzle": {"psnr": psnr, "ssim": 0.9, "lpips": None},
                          "mean": {"psnr": psnr - 5, "ssim": 0.8, "lpips": None, "psnr_union": psnr - 8, "ssim_union": 0.5,
                                   "lpips_union": None, "mask_iou": 0.85}}})
        _write(results / default["avatar"] / "evaluation.json", {"body_init": {"puzzle": {"psnr": 15.0, "ssim": 0.8}, "mean": {}}})
        for rule, secs in (("boothavatar", 100.0), ("variants/no_geo/boothavatar", 80.0), ("controlbooth", 20.0),
                           ("variants/no_geo/avatar", 10.0), ("variants/no_geo/evaluate_avatar", 5.0)):
            (results / "benchmarks" / rule).mkdir(parents=True, exist_ok=True)
            (results / "benchmarks" / rule / f"{s}.tsv").write_text(f"s\th:m:s\n{secs + i}\t0:01:40\n")


@pytest.fixture
def tables(tmp_path):
    results = tmp_path / "results"
    _micro(results)
    out = results / "tables" / "micro"
    entry.main(["--set", "micro", "--subjects", json.dumps(SUBJECTS), "--variants", json.dumps(["full", "no_geo"]), "--tracks", json.dumps(["full"]),
                "--backends", json.dumps({"a": "tiny", "b": "tiny"}), "--runs", "[18, 24]", "--results", str(results), "--out", str(out)])
    return out


def _rows(path):
    return {r["row"]: r for r in csv.DictReader(io.StringIO(path.read_text()))}


def test_tables_figures_means_and_na(tables):
    t1 = _rows(tables / "table1.csv")
    assert list(t1)[:3] == ["PFAvatar (ours: ControlBooth)", "DreamBooth (ours: vanilla ablation)", "Base model (ours: not personalized)"]
    assert float(t1["PFAvatar (ours: ControlBooth)"]["clip_i_body"]) == pytest.approx(0.85)  # mean of 0.8 and 0.9
    assert t1["PFAvatar (ours: ControlBooth)"]["dino_body"] == "n/a"
    assert t1["PFAvatar (ours: ControlBooth)"]["best_in"] == "clip_i_body"  # beats the base model's 0.5
    assert t1["PFAvatar (paper)"]["source"] == "paper" and float(t1["PFAvatar (paper)"]["clip_i_body"]) == 0.9016
    t4 = _rows(tables / "table4.csv")
    ours = [r for r in t4 if t4[r]["source"] == "ours"]
    assert ours == ["Full", "w/o L_geo"]  # the paper's order, only the variants run
    assert float(t4["Full"]["psnr"]) == pytest.approx(20.5) and float(t4["w/o L_geo"]["psnr"]) == pytest.approx(18.5)
    assert "psnr" in t4["Full"]["best_in"].split() and t4["Full"]["lpips"] == "n/a"
    t3 = _rows(tables / "table3.csv")
    assert float(t3["Body-only initialisation (ours)"]["psnr"]) == 15.0 and t3["Body-only initialisation (ours)"]["ssim_full"] == "n/a"


def test_tables_formats_captions_and_timing(tables):
    md = (tables / "table4.md").read_text()
    assert "**20.500**" in md and "*Full (paper)*" in md and "tiny random diffusion model" in md
    assert "evaluate.lpips_path is not set" in md and "n/a" in md
    tex = (tables / "table4.tex").read_text()
    assert "\\toprule" in tex and "\\textbf{20.500}" in tex and "\\textit{Full (paper)}" in tex and "\\mathcal{L}" in tex
    timing = _rows(tables / "timing.csv")
    assert float(timing["no_geo"]["boothavatar"]) == pytest.approx(80.5)
    assert float(timing["no_geo"]["added"]) == pytest.approx(80.5 + 10.5 + 5.5)  # its own runs; the rest is the default's
    assert timing["full"]["avatar"] == "n/a"  # no benchmark file: not a guess
    assert timing["full"]["added"] == "0.0"
    tmd = (tables / "timing.md").read_text()
    assert "20.5 (default run)" in tmd and "18 with sharing, 24 without" in tmd
    assert (tables / "tables.md").read_text().count("## Table") == 5


def test_tracks_table_sets_avatar_and_untextured_body_beside_the_known_body_rows(tables):
    t5 = _rows(tables / "table5.csv")
    assert [r for r in t5 if t5[r]["source"] == "ours"] == ["full: avatar", "full: untextured body"]
    assert float(t5["full: avatar"]["psnr"]) == pytest.approx(20.5) and float(t5["full: untextured body"]["psnr"]) == 15.0
    assert float(t5["PFAvatar (paper)"]["psnr"]) == 27.576 and "known-body" in (tables / "table5.md").read_text()
