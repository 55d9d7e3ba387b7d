"""The page's scripts: viewer.js bundled with three.js and three-vrm into one classic script,
and models.js carrying the models as base64 strings.

A page opened from file:// (a double click, no browser flags) may neither import ES modules nor
fetch or XHR other local files, and three.js ships ES modules only, so esbuild (installed with
three and three-vrm into .venv/node by `make setup`) bundles the viewer into an IIFE, and the
models come in a classic <script>, which file:// pages may load.
"""

from __future__ import annotations

import base64
import json
import os
import subprocess
from pathlib import Path

from pfavatar.errors import PfavatarError
from pfavatar.io.atomic import atomic_path, write_text

SOURCE = Path(__file__).with_name("viewer.js")
NODE_MODULES = Path(__file__).resolve().parents[2] / ".venv" / "node" / "node_modules"


def write_viewer(path: Path, node_modules: Path = NODE_MODULES) -> None:
    """Bundle viewer.js and its npm dependencies into one minified classic script at `path`."""
    esbuild = node_modules / ".bin" / "esbuild"
    missing = [p for p in (esbuild, node_modules / "three", node_modules / "@pixiv" / "three-vrm") if not p.exists()]
    if missing:
        raise PfavatarError(f"avatar page: {', '.join(map(str, missing))} missing; `make setup` installs esbuild, three "
                            f"and @pixiv/three-vrm into .venv/node (needs Node.js and npm)")
    with atomic_path(path) as tmp:
        run = subprocess.run([str(esbuild), str(SOURCE), "--bundle", "--format=iife", "--minify", "--log-level=error",
                              f"--outfile={tmp}"], capture_output=True, text=True,
                             env=dict(os.environ, NODE_PATH=str(node_modules)))
        if run.returncode != 0:
            raise PfavatarError(f"avatar page: esbuild could not bundle {SOURCE}:\n{run.stderr[-2000:]}")


def write_models(path: Path, **models: Path) -> None:
    """models.js: `window.PFAVATAR_MODELS = {name: base64 of the file, ...}`."""
    encoded = {k: base64.b64encode(Path(p).read_bytes()).decode("ascii") for k, p in models.items()}
    write_text(path, f"window.PFAVATAR_MODELS = {json.dumps(encoded)};\n")
