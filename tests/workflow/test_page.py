"""The avatar page of a finished micro chain in headless Chromium (Debian's package, software
WebGL), opened from file:// without flags, as a double click opens it: no console errors, no
failed requests, nothing requested beyond file://, an avatar on the canvas that walks, the VRM
loaded by three-vrm; and the same check fails on a broken page."""

import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from pfavatar.io.images import read_png
from support import ROOT

CHROMIUM = shutil.which("chromium")
NODE_MODULES = ROOT / ".venv" / "node" / "node_modules"
BACKGROUND = np.array([0xDD, 0xE3, 0xEA])  # the viewer canvas' data-background
REQUIRED_BONES = {"hips", "spine", "head", "leftUpperArm", "leftLowerArm", "leftHand", "rightUpperArm", "rightLowerArm",
                  "rightHand", "leftUpperLeg", "leftLowerLeg", "leftFoot", "rightUpperLeg", "rightLowerLeg", "rightFoot"}

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (apt-get install chromium; .ci/run installs it)")


def open_page(index, out) -> dict:
    """page_check.cjs' report on `index` (screenshots in `out`)."""
    assert (NODE_MODULES / "playwright-core").is_dir(), "make setup installs playwright-core into .venv/node"
    out.mkdir(parents=True, exist_ok=True)
    run = subprocess.run(["node", str(ROOT / "tests" / "workflow" / "page_check.cjs"), str(index), str(out)],
                         capture_output=True, text=True, timeout=300,
                         env=dict(os.environ, NODE_PATH=str(NODE_MODULES), CHROMIUM=CHROMIUM))
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def page(chain, tmp_path_factory):
    out = tmp_path_factory.mktemp("page")
    return open_page(chain / "avatar" / "micro" / "index.html", out), out


def test_page_opens_offline_without_errors(page):
    report, _ = page
    assert "error" not in report, report.get("error")
    assert report["console_errors"] == [] and report["failed"] == [], report
    assert report["requests"] and all(u.startswith(("file://", "blob:", "data:")) for u in report["requests"]), report["requests"]
    assert report["state"]["ready"] and report["state"]["animating"] and report["state"]["error"] is None
    assert report["open_s"] < 15, report["open_s"]


def _foreground(path) -> np.ndarray:
    return np.abs(read_png(path).astype(int) - BACKGROUND).max(-1) > 12


def _shows_an_avatar(fg: np.ndarray) -> bool:
    """The share of non-background pixels of a framed avatar: an empty, black or blank canvas falls outside."""
    return 0.01 < fg.mean() < 0.5


def test_canvas_shows_the_avatar_walking(page):
    _, out = page
    fg = _foreground(out / "canvas_a.png")
    assert _shows_an_avatar(fg), fg.mean()
    ys, xs = np.nonzero(fg)
    box = (slice(ys.min(), ys.max() + 1), slice(xs.min(), xs.max() + 1))
    a, b = (read_png(out / n).astype(int)[box] for n in ("canvas_a.png", "canvas_b.png"))
    changed = (np.abs(a - b).max(-1) > 24).mean()
    assert changed > 0.01, changed  # 0.5 s of the walk moves the limbs
    assert page[0]["walk_times"][0] != page[0]["walk_times"][1]


def test_vrm_loads_through_three_vrm(page):
    vrm = page[0]["state"]["vrm"]
    assert vrm and vrm["name"] == "micro" and REQUIRED_BONES <= set(vrm["bones"]), vrm


def test_exports_and_the_results_index(chain):
    avatar = chain / "avatar" / "micro"
    for name in ("index.html", "viewer.js", "models.js", "avatar_rigged.glb", "avatar.vrm", "avatar.obj", "avatar.mtl",
                 "avatar_texture.png", "exports.json", "views/gt_000.png", "contact_sheet.png"):
        assert (avatar / name).is_file(), name
    html = (avatar / "index.html").read_text()
    assert re.findall(r'<script src="([^"]+)"', html) == ["models.js", "viewer.js"]  # beside the page, no CDN
    assert 'href="avatar.vrm"' in html and 'src="turntable.mp4"' in html and 'src="views/gt_090.png"' in html
    # no height was given: the page says the avatar's size is the typical adult's, and how to give it
    assert "body stature" in html and "no height given" in html and "subjects.micro.height_m" in html
    index = (chain / "index.html").read_text()
    assert 'href="avatar/micro/index.html"' in index and 'href="report.html"' in index


def test_a_broken_page_fails_the_check(chain, tmp_path):
    """The check is not blind: the page with its models script missing is reported broken."""
    broken = tmp_path / "broken"
    shutil.copytree(chain / "avatar" / "micro", broken)
    (broken / "models.js").unlink()
    report = open_page(broken / "index.html", tmp_path / "shots")
    assert report["failed"] and report["state"]["error"] and not report["state"]["ready"]
    assert not _shows_an_avatar(_foreground(tmp_path / "shots" / "canvas_a.png"))
