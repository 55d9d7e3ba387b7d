"""The rule entry points end to end on the tiny backend: the priors rule on the body model's
skeleton maps, and every artifact of controlbooth/<subject>."""

import json

import cv2
import numpy as np
import pytest

from pfavatar.body.prior_poses import write_prior_poses
from pfavatar.config import to_dict
from pfavatar.diffusion.lora import LORA_FILE
from pfavatar.diffusion.skeletons import body_for
from pfavatar.entry import common, controlbooth, priors

from cb_support import RES


def test_priors_entry_reads_the_body_models_prior_poses(backend, tmp_path):
    """`priors.poses: body`: the prior set's skeletons and views are rule prior_poses' folder's."""
    poses = tmp_path / "prior_poses" / "2_64_0"
    write_prior_poses(poses, body_for(), n=2, size=64, seed=0)
    params = json.dumps({"num_images": 2, "resolution": 64, "steps": 2, "batch_size": 2, "poses": "body"})
    bj = json.dumps(to_dict(backend))
    pdir = tmp_path / "priors" / "woman_x"
    priors.main(["--params", params, "--backend", bj, "--class-word", "woman", "--poses", str(poses),
                 "--out", str(pdir), "--threads", "1"])
    items = json.loads((pdir / "index.json").read_text())["items"]
    assert len(items) == 2
    for i, item in enumerate(items):
        body_map = cv2.imread(str(poses / f"pose_{i:05d}.png"))
        assert body_map.any() and np.array_equal(cv2.imread(str(pdir / item["pose_map"])), body_map)
        view = json.loads((poses / f"pose_{i:05d}.json").read_text())["view"]
        assert item["view"] == view and f"{view} view" in item["prompt"]
    man = json.loads((pdir / "manifest.json").read_text())
    assert man["images"] == 2 and man["poses"]["folder"] == str(poses)


def test_priors_entry_without_the_body_folder_is_one_clear_line(backend, tmp_path, capsys):
    params = json.dumps({"num_images": 2, "resolution": 64, "steps": 1})
    with pytest.raises(SystemExit) as exc:
        common.run(priors.main, ["--params", params, "--backend", json.dumps(to_dict(backend)), "--class-word", "woman",
                                 "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("pfavatar: error: priors.poses = body") and "prior_poses/2_64_0" in err
    assert not (tmp_path / "o").exists()


def test_controlbooth_entry(backend, album_json, prior_dir, tmp_path):
    bj = json.dumps(to_dict(backend))
    out = tmp_path / "controlbooth" / "fake"
    params = {"max_steps": 4, "resolution": RES, "sample_steps": 2, "checkpoint_every": 2}
    controlbooth.main(["--params", json.dumps(params), "--backend", bj, "--samples", str(album_json), "--priors", str(prior_dir),
                       "--data-root", str(album_json.parents[2]), "--work", str(tmp_path / "work"), "--out", str(out)])
    for name in (LORA_FILE, "loss_log.json", "loss_log.csv", "loss_curves.png", "samples.png", "manifest.json"):
        assert (out / name).is_file(), name
    log = json.loads((out / "loss_log.json").read_text())
    assert [r["step"] for r in log["steps"]] == [1, 2, 3, 4] and {"rec", "cppl", "loss"} <= set(log["steps"][0])
    grid = cv2.imread(str(out / "samples.png"))
    assert grid.shape[0] > 3 * 100 and grid.shape[1] > 4 * 100  # 3 rows x 4 views
    man = json.loads((out / "manifest.json").read_text())
    assert man["steps"] == 4 and man["kind"] == "lora" and man["head_samples"] == 1


def test_missing_model_is_one_clear_line(album_json, tmp_path, capsys):
    bj = json.dumps({"base_model": str(tmp_path / "missing"), "controlnet": "tiny", "builtin_cache": str(tmp_path)})
    with pytest.raises(SystemExit) as exc:
        common.run(controlbooth.main, ["--params", json.dumps({"lambda_cppl": 0.0, "resolution": RES}), "--backend", bj,
                                       "--samples", str(album_json), "--data-root", str(album_json.parents[2]),
                                       "--work", str(tmp_path / "w"), "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("pfavatar: error: diffusion.base_model") and "not found" in err
