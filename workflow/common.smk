# Glue shared by all rules: config validation, per-stage params, album paths, the python call.
import json
import os
import sys
from pathlib import Path

ROOT = Path(workflow.basedir).resolve()
sys.path.insert(0, str(ROOT))
os.environ["PYTHONPATH"] = str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")

from pfavatar.errors import ConfigError
from pfavatar import settings
from pfavatar.config import to_dict

try:
    settings.validate(config)
except ConfigError as exc:
    raise WorkflowError(f"config/config.yaml: {exc}") from None

PY = f"{sys.executable} -m"
RESULTS = (ROOT / settings.PathsConfig(**(config.get("paths") or {})).results).resolve()
SUBJECT = r"[A-Za-z][A-Za-z0-9_-]{0,63}"

wildcard_constraints:
    subject=SUBJECT,


def stage_params(stage):
    """Snakemake params for a stage: the resolved config as JSON (tracked: edits rerun)."""
    def _params(wildcards):
        return json.dumps(settings.stage_dict(config, stage, wildcards.subject), sort_keys=True)
    return _params


def album(wildcards):
    path = settings.album_path(config, wildcards.subject, ROOT)
    return str(path)
