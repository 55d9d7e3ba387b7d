"""benchmarks/gpu_suite.py in its CPU smoke mode: every stage measured, the table printed."""

import json
import math

from benchmarks.gpu_suite import main


def test_smoke_suite_measures_every_stage_and_prints_the_table(tmp_path, capsys):
    out = tmp_path / "rows.json"
    main(["--smoke", "--device", "cpu", "--cache", str(tmp_path / "cache"), "--json", str(out)])
    rows = json.loads(out.read_text())
    printed = capsys.readouterr().out
    assert not [r for r in rows if r.get("error")]
    stages = [r["stage"] for r in rows]
    assert stages.count("controlbooth") == 4 and stages.count("priors") == 1 and stages.count("nerf render") == 1
    settings = {r["setting"] for r in rows if r["stage"] == "controlbooth"}
    assert {"lora, checkpointing off, 32 px", "full, checkpointing on, 32 px"} <= settings
    sds = [r for r in rows if r["stage"] == "boothavatar"]
    assert [r["setting"].split(" px")[0] for r in sds[:-2]] == ["render 16", "render 32"]
    assert sds[-2]["setting"] == "validation renders and checkpoints"
    assert math.isclose(sds[-1]["wall_s"], sum(r["wall_s"] for r in sds[:-1]))  # the schedule's stages add up
    for r in rows:
        assert r["wall_s"] is None or (math.isfinite(r["wall_s"]) and r["wall_s"] > 0), r
        assert r["setting"] in printed
    assert [r["ok"] is not None for r in rows].count(True) == 3  # ControlBooth default, priors, BoothAvatar: judged
    assert "| stage" in printed and "target" in printed
