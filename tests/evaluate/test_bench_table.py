"""Benchmark tables from fake results, and the bench/<set> target's place in the workflow."""

import csv
import io
import json

import pytest

from pfavatar.entry import bench as entry
from pfavatar.evaluate.bench_table import COLUMNS, NA, STAGES, bench_rows, to_csv, to_markdown
from support import planned_jobs, run_snakemake


def _write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def _evaluation(psnr, union=True):
    avatar = {"psnr": psnr, "ssim": 0.9, "mask_iou": 0.8, **({"psnr_union": psnr - 1} if union else {})}
    holdout = {"avatar": {"mean": {"psnr": psnr - 5, "ssim": 0.8, "lpips": None}}, "body_init": {"mean": {"psnr": 12.0, "ssim": 0.6, "lpips": None}}}
    return json.dumps({"avatar": {"mean": avatar}, "body_init": {"mean": {"psnr": 15.0, "ssim": 0.7, "mask_iou": 0.6}},
                       "holdout": holdout})


def _accuracy(pa):
    return json.dumps({"mean": {"pa_mpjpe_mm": pa, "mpjpe_mm": 2 * pa, "rotation_error_deg": 3.0,
                                "shape_vertex_error_mm": 7.0, "silhouette_iou": 0.9}})


@pytest.fixture
def results(tmp_path):
    """Subject a: everything; b: no psnr_union, no fit accuracy, no boothavatar benchmark."""
    for s, psnr in (("a", 20.0), ("b", 24.0)):
        _write(tmp_path / "avatar" / s / "evaluation.json", _evaluation(psnr, union=s == "a"))
        for stage in STAGES:
            if (s, stage) != ("b", "boothavatar"):
                _write(tmp_path / "benchmarks" / stage / f"{s}.tsv", "s\th:m:s\tmax_rss\n2.5\t0:00:02\t100.0\n")
    _write(tmp_path / "bodyfit" / "a" / "fit_accuracy.json", _accuracy(40.0))
    return tmp_path


def test_rows_missing_figures_and_mean(results):
    a, b, mean = bench_rows(results, {"a": "a", "b": "b"})
    assert a["psnr"] == 20.0 and a["psnr_union"] == 19.0 and a["body_psnr"] == 15.0 and a["pa_mpjpe_mm"] == 40.0
    assert a["holdout_psnr"] == 15.0 and a["holdout_body_psnr"] == 12.0 and a["holdout_lpips"] is None  # beside the GT scores
    assert a["time_synth_s"] == 2.5 and a["time_total_s"] == pytest.approx(2.5 * len(STAGES))
    assert b["psnr_union"] is None and b["pa_mpjpe_mm"] is None and b["fit_silhouette_iou"] is None
    assert b["time_boothavatar_s"] is None and b["time_total_s"] is None  # never a partial total
    assert mean["subject"] == "mean" and mean["psnr"] == 22.0 and mean["ssim"] == pytest.approx(0.9)
    assert mean["psnr_union"] is None and mean["pa_mpjpe_mm"] is None and mean["time_total_s"] is None
    assert mean["time_ingest_s"] == 2.5


def test_real_album_has_no_synth_stage(results):
    (row, _) = bench_rows(results, {"a": None})
    assert row["time_synth_s"] is None and row["time_total_s"] == pytest.approx(2.5 * (len(STAGES) - 1))


def test_csv_and_markdown(results):
    rows = bench_rows(results, {"a": "a", "b": "b"})
    parsed = list(csv.DictReader(io.StringIO(to_csv(rows))))
    assert [r["subject"] for r in parsed] == ["a", "b", "mean"] and tuple(parsed[0]) == COLUMNS
    assert float(parsed[0]["psnr"]) == 20.0 and parsed[1]["pa_mpjpe_mm"] == NA and parsed[2]["psnr"] == "22.0"
    md = to_markdown(rows, "bench t").splitlines()
    table = [line for line in md if line.startswith("|")]
    assert len(table) == 2 + 3 and all(line.count("|") == len(COLUMNS) for line in table)  # the track is a heading
    assert "| b | 24.00 | n/a |" in md[-2] and md[-1].startswith("| mean | 22.00 | n/a |")


def test_tracks_are_row_groups_read_from_their_routes(results):
    """A track reads each stage from its route: its own copy where it changed the stage (and
    that copy's benchmark file), the default output where it shares it; gains are avatar
    minus the untextured body."""
    _write(results / "variants" / "height" / "avatar" / "a" / "evaluation.json", _evaluation(23.0))
    _write(results / "variants" / "height" / "bodyfit" / "a" / "fit_accuracy.json", _accuracy(30.0))
    _write(results / "benchmarks" / "variants" / "height" / "bodyfit" / "a.tsv", "s\n7.5\n")
    own = {"avatar": "variants/height/avatar/a", "bodyfit": "variants/height/bodyfit/a", "boothavatar": "variants/height/boothavatar/a"}
    rows = bench_rows(results, {"a": "a"}, {"blind": {}, "height": {"a": own}})
    assert [(r["track"], r["subject"]) for r in rows] == [("blind", "a"), ("blind", "mean"), ("height", "a"), ("height", "mean")]
    blind, height = rows[0], rows[2]
    assert blind["psnr"] == 20.0 and height["psnr"] == 23.0 and height["pa_mpjpe_mm"] == 30.0
    assert height["gain_psnr"] == 8.0 and blind["gain_psnr"] == 5.0 and height["gain_psnr_union"] is None  # no body union
    assert height["time_bodyfit_s"] == 7.5 and blind["time_bodyfit_s"] == 2.5 and height["time_ingest_s"] == 2.5
    assert height["time_boothavatar_s"] is None  # its own copy has no benchmark file
    md = to_markdown(rows, "bench t")
    assert "## blind: nothing given" in md and "## height: the stature given" in md
    assert md.index("## blind") < md.index("| a | 20.00") < md.index("## height") < md.index("| a | 23.00")


def test_entry_writes_the_folder(results):
    out = results / "bench" / "t"
    entry.main(["--set", "t", "--subjects", json.dumps({"a": "a", "b": "b"}), "--results", str(results),
                "--out", str(out), "--log", str(results / "logs" / "bench" / "t.log")])
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "table.csv", "table.md"]
    assert (out / "table.csv").read_text() == to_csv(bench_rows(results, {"a": "a", "b": "b"}))


def test_dry_run_lists_every_stage_of_every_subject(tmp_path):
    proc = run_snakemake(tmp_path / "results", ["bench/synth5"], flags=("-n",))
    out = proc.stdout + proc.stderr
    assert planned_jobs(out) == {
        "synth", "ingest", "segment", "pose", "crops", "captions", "prep", "prior_poses", "priors",
        "controlbooth", "bodyfit", "boothavatar", "avatar", "bench",
        "bodyfit_variant", "boothavatar_variant", "avatar_variant",  # the height and gt_body tracks
    }
    assert all(f"avatar/synth5_{x}" in out for x in "abcde")
    for track in ("height", "gt_body"):  # blind is the default run; no track retrains ControlBooth
        assert all(f"variants/{track}/avatar/synth5_{x}" in out for x in "abcde")
    assert "variants/blind/" not in out and "variants/height/controlbooth" not in out


def test_unknown_set_is_named(tmp_path):
    proc = run_snakemake(tmp_path / "results", ["bench/nope"], flags=("-n",), check=False)
    assert proc.returncode != 0 and "bench/nope: no such set under bench.sets" in proc.stdout + proc.stderr
