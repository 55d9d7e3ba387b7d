# What must be Snakemake: config validation at load, wildcard constraints, the python call, and the
# input and param functions the rule files use (rule files hold rules only). Each is a thin wrapper
# of the package: what a rule reads and tracks is its row of the stage table (pfavatar.stages,
# through pfavatar.tracking), where its inputs come from is pfavatar.inputs.
import functools
import json
import sys
from pathlib import Path

from snakemake.io import IOFile
from snakemake.settings.types import DeploymentMethod
from snakemake.utils import min_version, validate

from pfavatar import workflow_config
from pfavatar.errors import PfavatarError
from pfavatar.inputs import Inputs, video_args as _video_args
from pfavatar.names import SAFE_NAME
from pfavatar.stages import STAGES, SUBJECT as SUBJECT_SCOPE
from pfavatar.tracking import StageJSON, Tracker, digest, only_edit

min_version("9.0")

ROOT = Path(workflow.basedir).resolve()
try:
    workflow_config.validate(config)
except PfavatarError as exc:
    raise WorkflowError(f"config/config.yaml: {exc}") from None
# The same rules as a JSON schema (generated from the dataclasses: pfavatar.config_schema), for editors
# and tools. The dataclasses fill the defaults, so the config stays as written (its digests too).
validate(config, str(ROOT / "workflow" / "schemas" / "config.schema.json"), set_default=False)

PATHS = workflow_config.PathsConfig(**(config.get("paths") or {}))
RESULTS = (ROOT / PATHS.results).resolve()
SUBJECT = SAFE_NAME.pattern.strip("^$")
INPUTS = Inputs(config, ROOT, RESULTS)
TRACKER = Tracker(config, ROOT, RESULTS)
VARIANTS = INPUTS.variants

# The stages run `python -m pfavatar.entry.<stage>`: the interpreter of this Snakemake (the
# project's .venv) by default, the rule's conda env with --software-deployment-method conda.
if DeploymentMethod.CONDA in workflow.deployment_settings.deployment_method:
    shell.prefix(f"export PYTHONPATH={ROOT}; ")
else:
    shell.prefix(f"export PATH={Path(sys.executable).parent}:$PATH; ")

wildcard_constraints:
    subject=SUBJECT,


def _stops(function):
    """A package error (a missing album, an unknown set) stops the workflow with its one line."""
    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        try:
            return function(*args, **kwargs)
        except PfavatarError as exc:
            raise WorkflowError(str(exc)) from None
    return wrapper


# ---- who a rule's wildcards resolve the config for ----

def subject_of(wildcards):
    """(subject, variant) of a rule's wildcards: the settings its stages resolve to."""
    return wildcards.subject, getattr(wildcards, "variant", None)


def synth_subject(wildcards):
    """The subject named like synthetic album {name} (its profile/overrides apply), else none."""
    return (wildcards.name, None) if wildcards.name in INPUTS.configured else None


@_stops
def prior_subject(wildcards):
    """(subject, variant) whose settings define the prior set."""
    return INPUTS.prior_subject(wildcards.prior_set)


# ---- configs handed and tracked (the stage table) ----

def _who(stage, subject, wildcards):
    """(subject, variant) the row's per-subject sections resolve for; None for a rule that reads only global ones."""
    return subject(wildcards) if subject and SUBJECT_SCOPE in STAGES[stage].reads.values() else None


def stage_json(stage, section=None, subject=subject_of, refine=None):
    """Param function (untracked): a section `stage`'s row reads (its own by default), resolved at
    the row's scope, as JSON. When the recorded digest of the output differs, say what changed."""
    def _json(wildcards, output):
        name, raw = TRACKER.handed(stage, section, _who(stage, subject, wildcards), refine(wildcards) if refine else None)
        _explain(name, raw, output[0])
        return StageJSON(json.dumps(raw, sort_keys=True))
    _json.handed = (stage, section or STAGES[stage].config)  # checked against the table by the tests
    return _stops(_json)


def digests(stage, subject=subject_of, refine=None):
    """Param function (tracked): "section:digest ..." of every section `stage`'s row reads."""
    def _digests(wildcards):
        return TRACKER.digests(stage, _who(stage, subject, wildcards), refine(wildcards) if refine else None)
    _digests.tracked = stage
    return _stops(_digests)


_EXPLAINED = set()


def _explain(section, raw, output):
    """Name the keys whose edit makes `output` rerun (Snakemake itself shows only digests)."""
    if (section, output) in _EXPLAINED:
        return
    _EXPLAINED.add((section, output))
    what = TRACKER.changes(section, raw, workflow.persistence.params(IOFile(output)) or [])
    if what:
        print(f"pfavatar: {output} reruns for {section} config: {what}", file=sys.stderr)


def torch_device(wildcards):
    """Param function (untracked: the device changes no result): `diffusion.device`, the device
    of every torch stage, for stages that load no diffusion model."""
    return workflow_config.stage_config(config, "diffusion", *subject_of(wildcards)).device


def tryon_edit(wildcards):
    """Try-on tracks and is handed only the edit it makes: adding or changing another edit reruns nothing."""
    return only_edit(wildcards.edit)


# ---- subjects and albums ----

@_stops
def album(wildcards):
    return str(INPUTS.album(wildcards.subject))


def synth_album(wildcards):
    return INPUTS.synth_album(wildcards.subject)


@_stops
def album_state(wildcards):
    return INPUTS.album_state(wildcards.subject)


@_stops
def captions_file(wildcards):
    return INPUTS.captions_file(wildcards.subject)


def subject_words(wildcards):
    return INPUTS.subject_words(wildcards.subject)


def caption_token(wildcards):
    return workflow_config.stage_config(config, "captions", wildcards.subject).token


def class_word(wildcards):
    return workflow_config.subject_config(config, wildcards.subject).class_word


# ---- prior sets (stage 1) ----

def subject_priors(wildcards):
    return INPUTS.subject_priors(*subject_of(wildcards))


@_stops
def prior_pose_maps(wildcards):
    return INPUTS.prior_pose_maps(wildcards.prior_set)


def prior_class_word(wildcards):
    return workflow_config.subject_config(config, prior_subject(wildcards)[0]).class_word


def prior_pose_conditioning(wildcards):
    return str(workflow_config.stage_config(config, "controlbooth", *prior_subject(wildcards)).pose_conditioning).lower()


# ---- benchmark sets, ablation variants, tables ----

@_stops
def bench_inputs(wildcards):
    return INPUTS.bench_inputs(wildcards.bench_set)


@_stops
def bench_subjects(wildcards):
    return json.dumps({s: INPUTS.synth_name(s) for s in INPUTS.bench_subjects(wildcards.bench_set)})


@_stops
def bench_routes(wildcards):
    return json.dumps(INPUTS.bench_routes(wildcards.bench_set))


def routed(stage):
    """Input function: `stage`'s output for the wildcards' subject under their variant (the
    default output when the variant leaves that stage and everything upstream alone)."""
    return lambda wc: INPUTS.route(stage, wc.subject, wc.variant)


def variant_routes(wildcards):
    return json.dumps(INPUTS.routes(wildcards.subject, wildcards.variant))


def avatar_report(folder, subcategory="{subject}"):
    """The finished avatar's folder, with its summary, loss curves and turntable in the report (the
    caption path is relative to the rule files)."""
    return report(directory(folder), patterns=["{name,summary|loss_curves}.png", "{name,turntable}.mp4"],
                  caption="../report/summary.rst", category="Avatar", subcategory=subcategory, labels={"file": "{name}"})


@_stops
def table_inputs(wildcards):
    return INPUTS.table_inputs(wildcards.table_set)


@_stops
def table_subjects(wildcards):
    return json.dumps(list(INPUTS.table_subjects(wildcards.table_set)))


def table_variants():
    return json.dumps(list(workflow_config.table_variants(config)))


def table_tracks():
    return json.dumps(list(workflow_config.bench_config(config).tracks))


@_stops
def stage_runs(wildcards):
    return json.dumps(INPUTS.stage_runs(wildcards.table_set))


@_stops
def table_backends(wildcards):
    return json.dumps(INPUTS.table_backends(wildcards.table_set))


# ---- motions and videos that drive the avatar ----

@_stops
def motion_file(wildcards):
    return INPUTS.motion_file(wildcards.subject, wildcards.motion)


@_stops
def reenact_video(wildcards):
    return INPUTS.reenact_video(wildcards.subject, wildcards.video)


def video_args(wildcards, input):
    return _video_args(input.video[0])
