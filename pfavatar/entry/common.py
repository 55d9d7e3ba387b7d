"""Shared plumbing for the thin per-rule entry points.

Every entry point takes `--params <json>` (its resolved config section; Snakemake does not track
the JSON itself but a short digest per section, so editing it reruns the rule: pfavatar.tracking),
paths, and a `--log`. A PfavatarError is
printed as one clear line (no traceback) and exits 2.
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import shutil
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

from pfavatar.config import config_hash, from_dict, to_dict
from pfavatar.errors import PfavatarError

log = logging.getLogger("pfavatar")


def parser(description: str, threads: int | None = None) -> argparse.ArgumentParser:
    """The common arguments; `threads` (a default) adds --threads for torch stages."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--params", default="{}", help="resolved stage config as JSON")
    p.add_argument("--log", default=None, help="log file")
    if threads is not None:
        p.add_argument("--threads", type=int, default=threads, help="torch CPU threads (0 = torch's default)")
    return p


def add_device(p: argparse.ArgumentParser) -> None:
    """--device: the torch device of a stage that loads no diffusion model (the workflow passes
    `diffusion.device`, the one device setting of every torch stage)."""
    p.add_argument("--device", default="auto", help="auto (cuda when available) | cpu | cuda | cuda:N")


def device(spec: str):
    """The torch device of a `--device` value."""
    from pfavatar.device import resolve_device

    return resolve_device(spec)


def backend_device(backend_json: str):
    """The torch device of a stage given the resolved `diffusion` config (its `device`)."""
    from pfavatar.diffusion.backends import DiffusionConfig, device_of

    return device_of(from_dict(DiffusionConfig, json.loads(backend_json), prefix="diffusion"))


def start(args: argparse.Namespace) -> None:
    """Log to the rule's log file; pin torch's CPU threads when asked (the rules pass their
    `threads:`: on a loaded 2-core machine two torch threads ran 10-20x slower than one)."""
    setup_logging(args.log)
    if getattr(args, "threads", 0):
        import torch

        torch.set_num_threads(args.threads)


def setup_logging(path: str | None) -> None:
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr)]
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        handlers.append(logging.FileHandler(path, mode="w"))
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s", handlers=handlers, force=True)


def parse_params(cls: type, params_json: str, stage: str):
    """The stage's typed config; logged in full (the workflow tracks only its digest)."""
    cfg = from_dict(cls, json.loads(params_json), prefix=stage)
    log.info("%s config %s: %s", stage, config_hash(cfg)[:10], json.dumps(to_dict(cfg), sort_keys=True))
    return cfg


def manifest(stage: str, cfg: Any, seed: int | None, started: float, **extra) -> dict:
    """What produced an artifact: config hash, package versions, seed, wall time."""
    versions = {}
    for pkg in ("torch", "numpy", "opencv-contrib-python-headless", "mediapipe", "diffusers", "anny", "OpenImageIO"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    from pfavatar import __version__

    return {
        "stage": stage,
        "pfavatar": __version__,
        "config_hash": config_hash(cfg),
        "config": to_dict(cfg),
        "seed": seed,
        "wall_time_s": round(time.time() - started, 3),
        "python": platform.python_version(),
        "versions": versions,
        **extra,
    }


def clear_work(work: str | Path) -> None:
    """Remove a finished stage's resumable state: it must never pass for an interrupted run's."""
    shutil.rmtree(work, ignore_errors=True)


def run(main: Callable[[list[str] | None], None], argv: list[str] | None = None) -> None:
    """Call `main`, turning user errors into one readable line and exit status 2."""
    try:
        main(argv)
    except PfavatarError as exc:
        log.error("%s", exc)
        print(f"pfavatar: error: {exc}", file=sys.stderr)
        sys.exit(2)
