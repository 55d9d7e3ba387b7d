"""The rule entry points end to end on the tiny backend: every artifact of controlbooth/<subject>."""

import json

import cv2
import pytest

from pfavatar.config import to_dict
from pfavatar.diffusion.lora import LORA_FILE
from pfavatar.entry import controlbooth, priors

from cb_support import RES


def test_priors_and_controlbooth_entries(backend, album_json, tmp_path):
    bj = json.dumps(to_dict(backend))
    pdir = tmp_path / "priors" / "woman_x"
    priors.main(["--params", json.dumps({"num_images": 2, "resolution": RES, "steps": 2, "batch_size": 2}),
                 "--backend", bj, "--class-word", "woman", "--out", str(pdir), "--threads", "1"])
    assert json.loads((pdir / "manifest.json").read_text())["images"] == 2
    out = tmp_path / "controlbooth" / "fake"
    params = {"max_steps": 4, "resolution": RES, "sample_steps": 2, "checkpoint_every": 2}
    controlbooth.main(["--params", json.dumps(params), "--backend", bj, "--samples", str(album_json), "--priors", str(pdir),
                       "--data-root", str(album_json.parents[2]), "--work", str(tmp_path / "work"), "--out", str(out)])
    for name in (LORA_FILE, "loss_log.json", "loss_log.csv", "loss.png", "samples.png", "manifest.json"):
        assert (out / name).is_file(), name
    log = json.loads((out / "loss_log.json").read_text())
    assert [r["step"] for r in log["steps"]] == [1, 2, 3, 4] and {"rec", "cppl", "loss"} <= set(log["steps"][0])
    grid = cv2.imread(str(out / "samples.png"))
    assert grid.shape[0] > 3 * 100 and grid.shape[1] > 4 * 100  # 3 rows x 4 views
    man = json.loads((out / "manifest.json").read_text())
    assert man["steps"] == 4 and man["kind"] == "lora" and man["head_samples"] == 1


def test_missing_model_is_one_clear_line(album_json, tmp_path, capsys):
    from pfavatar.entry import common

    bj = json.dumps({"base_model": str(tmp_path / "missing"), "controlnet": "tiny", "tiny_cache": str(tmp_path)})
    with pytest.raises(SystemExit) as exc:
        common.run(controlbooth.main, ["--params", json.dumps({"lambda_cppl": 0.0, "resolution": RES}), "--backend", bj,
                                       "--samples", str(album_json), "--data-root", str(album_json.parents[2]),
                                       "--work", str(tmp_path / "w"), "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("pfavatar: error: diffusion.base_model") and "not found" in err
