"""The whole chain (synth -> ... -> avatar/) through the real workflow at micro settings, and
what a user sees afterwards: reruns plan nothing, an edit plans only the stages that read it
and says which keys changed, a forced rerun trains again instead of resuming a finished run."""

import json
import math

from support import MICRO, planned_jobs, run_snakemake


def edit(tmp_path, text):
    path = tmp_path / "edit.yaml"
    path.write_text(text)
    return path


def dry_run(results, *configs, target="avatar/micro"):
    proc = run_snakemake(results, [target], flags=("-n",), configfiles=(MICRO, *configs))
    return proc.stdout + proc.stderr


def test_every_stage_wrote_its_outputs(chain):
    avatar = chain / "avatar" / "micro"
    for name in ("summary.png", "turntable.mp4", "avatar.glb", "evaluation.json", "manifest.json"):
        assert (avatar / name).is_file(), name
    scores = json.loads((avatar / "evaluation.json").read_text())
    assert 5.0 < scores["avatar"]["mean"]["psnr"] < 60.0
    held_out = [r["id"] for r in json.loads((avatar / "album_report.json").read_text()) if r.get("holdout")]
    assert len(held_out) == 1 and [p["id"] for p in scores["holdout"]["avatar"]["photos"]] == held_out
    for key in ("avatar", "body_init"):  # the quality figure without ground truth, and its untextured baseline
        assert all(math.isfinite(scores["holdout"][key]["mean"][m]) for m in ("psnr", "ssim")), scores["holdout"]
        assert 0.0 < scores["holdout"][key]["mean"]["coverage"] <= 1.0, scores["holdout"]  # the render reaches the person
    refined = json.loads((avatar / "photo_params.json").read_text())
    assert refined and all("w2c" in r and math.isfinite(r["rotation_deg"]) for r in refined)
    assert math.isfinite(scores["fit_refined"]["mean"]["rotation_error_deg"])
    assert (chain / "boothavatar" / "micro" / "avatar.safetensors").is_file()
    assert (chain / "controlbooth" / "micro" / "pytorch_lora_weights.safetensors").is_file()
    assert json.loads((chain / "bodyfit" / "micro" / "fit.json").read_text())["photos"]
    # finished stages leave no resumable state behind
    assert not (chain / "work" / "boothavatar" / "micro").exists()
    assert not (chain / "work" / "controlbooth" / "micro").exists()


def test_second_run_has_nothing_to_do(chain):
    out = dry_run(chain)
    assert "Nothing to be done" in out and planned_jobs(out) == set()


def test_body_shape_edit_plans_only_the_stages_that_read_the_body(chain, tmp_path):
    shape = edit(tmp_path, "subjects:\n  micro:\n    overrides: {body: {shape: {height: 0.6}}}\n")
    out = dry_run(chain, shape)
    assert planned_jobs(out) == {"bodyfit", "boothavatar", "avatar"}
    assert "bodyfit/micro reruns for body config: body.shape.height: '(unset)' -> 0.6" in out


def test_config_edit_reason_is_short_and_names_the_key(chain, tmp_path):
    guidance = edit(tmp_path, "boothavatar:\n  sds:\n    guidance_scale: 5.0\n")
    out = dry_run(chain, guidance)
    assert planned_jobs(out) == {"boothavatar", "avatar"}
    assert "boothavatar/micro reruns for boothavatar config: boothavatar.sds.guidance_scale: 7.5 -> 5.0" in out
    reasons = [line for line in out.splitlines() if line.strip().startswith("reason:")]
    assert reasons and sum(len(r) for r in reasons) < 1000, reasons


def test_forced_rerun_trains_again(chain):
    before = (chain / "boothavatar" / "micro" / "avatar.safetensors").stat().st_mtime_ns
    run_snakemake(chain, ["boothavatar/micro"], flags=("--forcerun", "boothavatar"), configfiles=(MICRO,))
    log = (chain / "logs" / "boothavatar" / "micro.log").read_text()
    assert "resumed" not in log and "trained 4 steps" in log
    assert (chain / "boothavatar" / "micro" / "avatar.safetensors").stat().st_mtime_ns != before
