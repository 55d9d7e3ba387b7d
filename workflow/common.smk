# Shared by the whole workflow (config validation, subjects and their albums, per-stage
# configs tracked by digest, prior sets, synthetic albums, benchmark sets, the python call).
# Rule files hold rules only; everything they call is defined here.
import json
import sys
from pathlib import Path

from snakemake.io import IOFile
from snakemake.settings.types import DeploymentMethod
from snakemake.utils import min_version, validate

from pfavatar import settings
from pfavatar import variants as variant_plan
from pfavatar.diffusion.priors import BODY_POSES, body_poses_folder, prior_set_name
from pfavatar.errors import ConfigError
from pfavatar.io.photos import list_album

min_version("9.0")

ROOT = Path(workflow.basedir).resolve()
try:
    settings.validate(config)
except ConfigError as exc:
    raise WorkflowError(f"config/config.yaml: {exc}") from None
# The same rules as a JSON schema (generated from the dataclasses: pfavatar.schema), for editors
# and tools. The dataclasses fill the defaults, so the config stays as written (its digests too).
validate(config, str(ROOT / "workflow" / "schemas" / "config.schema.json"), set_default=False)

PATHS = settings.PathsConfig(**(config.get("paths") or {}))
RESULTS = (ROOT / PATHS.results).resolve()
SUBJECT = r"[A-Za-z][A-Za-z0-9_-]{0,63}"
CONFIGURED = set(config.get("subjects") or {})

# The stages run `python -m pfavatar.entry.<stage>`: the interpreter of this Snakemake (the
# project's .venv) by default, the rule's conda env with --software-deployment-method conda.
if DeploymentMethod.CONDA in workflow.deployment_settings.deployment_method:
    shell.prefix(f"export PYTHONPATH={ROOT}; ")
else:
    shell.prefix(f"export PATH={Path(sys.executable).parent}:$PATH; ")

wildcard_constraints:
    subject=SUBJECT,


# ---- subjects and albums ----

_ANNOUNCED = set()


def album(wildcards):
    """The subject's album folder. A folder <paths.data>/<subject>/images is a subject even
    without a config entry (defaults apply; said once per run)."""
    subject = wildcards.subject
    path = settings.album_path(config, subject, ROOT)
    if subject not in CONFIGURED and subject not in _ANNOUNCED:
        _ANNOUNCED.add(subject)
        if not path.is_dir():
            raise WorkflowError(
                f"{subject}: no album folder {path} and no subjects.{subject} entry in config/config.yaml. "
                f"Put the photos in {PATHS.data}/{subject}/images/, or add the subject under subjects: with its album path"
            )
        print(
            f"pfavatar: subject {subject!r} has no entry in config/config.yaml; using the defaults "
            f"(class word 'person', no attributes, the default models) for {path}. To change them, add "
            f"under subjects:  {subject}: {{class_word: woman, attributes: [], profile: demo}}",
            file=sys.stderr,
        )
    return str(path)


def subject_of(wildcards):
    """(subject, variant) of a rule's wildcards: the settings its stages resolve to."""
    return wildcards.subject, getattr(wildcards, "variant", None)


def torch_device(wildcards):
    """Param function (untracked: the device changes no result): `diffusion.device`, the device
    of every torch stage, for stages that load no diffusion model."""
    return settings.stage_config(config, "diffusion", *subject_of(wildcards)).device


def synth_name(subject):
    """The synthetic album name of a subject whose album is under data/synth/<name>/, else None."""
    path = settings.album_path(config, subject, ROOT)
    synth_root = RESULTS / "data" / "synth"
    if path.is_relative_to(synth_root) and path != synth_root:
        return path.relative_to(synth_root).parts[0]
    return None


def synth_album(wildcards):
    """For rules that read a subject's album: the synth rule's output when that album is
    synthetic, else nothing."""
    name = synth_name(wildcards.subject)
    return [f"data/synth/{name}"] if name else []


def album_state(wildcards):
    """Param (tracked) of a user's album: a digest of its file names, sizes and times, so an
    added, removed or edited photo reruns ingest. (Listing the files as inputs would break on
    names that look like wildcards.) A synthetic album is the synth rule's output instead."""
    if synth_name(wildcards.subject):
        return "album: synthetic"
    folder = Path(album(wildcards))
    files = list_album(folder) if folder.is_dir() else []
    stamp = [(str(p.relative_to(folder)), p.stat().st_size, p.stat().st_mtime_ns) for p in files]
    return f"album:{settings.digest(stamp)} ({len(files)} files)"


def captions_file(wildcards):
    """The optional per-image captions file next to the album folder."""
    path = Path(album(wildcards)).parent / settings.stage_config(config, "captions", wildcards.subject).file
    return [str(path)] if path.is_file() else []


def subject_words(wildcards):
    """What captions read from the subject entry: its class word and attributes."""
    sub = settings.subject_config(config, wildcards.subject)
    return json.dumps({"class_word": sub.class_word, "attributes": list(sub.attributes)})


# ---- per-stage configs ----

class StageJSON(str):
    """A stage's resolved config as JSON for the command line. Snakemake cannot represent
    this type, so it does not track it: the short digest (`digests`) is tracked instead."""


def resolved(stage, who=None, section=None):
    """The stage's merged config (defaults <- profile <- subject <- variant) for `who` =
    (subject, variant) or None (the global section), its paths made absolute; `section` picks a
    sub-mapping (e.g. ("album", "fit"))."""
    raw = settings.anchored(stage, settings.stage_dict(config, stage, *(who or ())), ROOT)
    for key in section or ():
        raw = raw.get(key) or {}
    return raw


def _record(stage, raw):
    """Keep the resolved config by digest, so a later rerun can say which keys changed."""
    key = settings.digest(raw)
    path = RESULTS / "work" / "configs" / stage / f"{key}.json"
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(raw, sort_keys=True))
    return key


def stage_json(stage, subject=subject_of, section=None):
    """Param function: the stage's resolved config as JSON (untracked; see `digests`).
    When the recorded digest of the output differs, print what changed."""
    def _json(wildcards, output):
        raw = resolved(stage, subject(wildcards) if subject else None, section)
        _explain(stage, raw, output[0])
        return StageJSON(json.dumps(raw, sort_keys=True))
    return _json


def digests(*stages, subject=subject_of, sections=None, global_stages=()):
    """Param function (tracked): "stage:digest ..." of the configs a rule reads; `global_stages`
    are read without the subject's profile and overrides."""
    sections = sections or {}
    def _digests(wildcards):
        who = subject(wildcards) if subject else None
        return " ".join(
            f"{s}:{_record(s, resolved(s, None if s in global_stages else who, sections.get(s)))}" for s in stages
        )
    return _digests


_EXPLAINED = set()


def _explain(stage, raw, output):
    """Name the keys whose edit makes `output` rerun (Snakemake itself shows only digests)."""
    if (stage, output) in _EXPLAINED:
        return
    _EXPLAINED.add((stage, output))
    recorded = workflow.persistence.params(IOFile(output)) or []
    old = [tok.split(":", 1)[1] for value in recorded for tok in value.strip("'\"").split() if tok.startswith(f"{stage}:")]
    if not old or old[0] == settings.digest(raw):
        return
    before = RESULTS / "work" / "configs" / stage / f"{old[0]}.json"
    if before.is_file():
        changes = settings.config_changes(stage, json.loads(before.read_text()), raw)
        what = "; ".join(changes) if changes else "no key (only how it is written)"
    else:
        what = "settings changed (the previous ones were not recorded)"
    print(f"pfavatar: {output} reruns for {stage} config: {what}", file=sys.stderr)


# ---- prior sets (stage 1) ----

def prior_set(subject, variant=None):
    """Name of the prior set a subject (under a variant) trains with (class word + prior/backend/body
    settings). The body config is the global `body` section: the one rule prior_poses draws with."""
    return prior_set_name(
        settings.stage_config(config, "priors", subject, variant),
        settings.stage_config(config, "diffusion", subject, variant),
        settings.subject_config(config, subject).class_word,
        settings.stage_config(config, "controlbooth", subject, variant).pose_conditioning,
        settings.stage_config(config, "body"),
    )


def _album_folders():
    """Subjects that exist as <paths.data>/<subject>/images without a config entry."""
    data = ROOT / PATHS.data
    if not data.is_dir():
        return []
    return [p.name for p in sorted(data.iterdir()) if (p / "images").is_dir() and p.name not in CONFIGURED and settings.SAFE_NAME.match(p.name)]


VARIANTS = settings.variant_names(config)

# prior set name -> the first (subject, variant) that uses it (its resolved settings define the set)
PRIOR_SETS = {}
for _subject in config.get("subjects") or {}:
    for _variant in (None, *VARIANTS):
        PRIOR_SETS.setdefault(prior_set(_subject, _variant), (_subject, _variant))
for _subject in _album_folders():
    PRIOR_SETS.setdefault(prior_set(_subject), (_subject, None))


def subject_priors(wildcards):
    subject, variant = subject_of(wildcards)
    if settings.stage_config(config, "controlbooth", subject, variant).lambda_cppl <= 0:
        return []
    name = prior_set(subject, variant)
    PRIOR_SETS.setdefault(name, (subject, variant))
    return [f"priors/{name}"]


def prior_subject(wildcards):
    """(subject, variant) whose settings define the prior set."""
    if wildcards.prior_set not in PRIOR_SETS:
        raise WorkflowError(
            f"priors/{wildcards.prior_set}: this prior set belongs to no subject's current settings "
            f"(prior sets are named by class word and settings hash). Build priors through a subject's "
            f"target instead, e.g. controlbooth/<subject>; the current sets are {sorted(PRIOR_SETS)}"
        )
    return PRIOR_SETS[wildcards.prior_set]


def prior_pose_maps(wildcards):
    """The skeleton-map folder: the prior_poses output (priors.poses: body, n = num_images,
    size = resolution, seed = seed) or the user's folder (relative to results/)."""
    cfg = settings.stage_config(config, "priors", *prior_subject(wildcards))
    return body_poses_folder(cfg) if cfg.poses == BODY_POSES else cfg.poses


# ---- synthetic albums and benchmark sets ----

def synth_subject(wildcards):
    """The subject named like synthetic album {name} (its profile/overrides apply), else none."""
    return (wildcards.name, None) if wildcards.name in CONFIGURED else None


def bench_subjects(wildcards):
    sets = settings.bench_config(config).sets
    if wildcards.bench_set not in sets:
        raise WorkflowError(f"bench/{wildcards.bench_set}: no such set under bench.sets; known: {sorted(sets)}")
    return sets[wildcards.bench_set]


def bench_routes(wildcards):
    """{track: {subject: {stage: output folder}}} of a benchmark set (config `bench.tracks`; none:
    one unnamed track, the default run)."""
    return {t or "": {s: {st: variant_plan.stage_path(config, st, s, t) for st in variant_plan.STAGES}
                      for s in bench_subjects(wildcards)} for t in settings.bench_config(config).tracks or (None,)}


def bench_inputs(wildcards):
    """The finished avatar and body fit of every subject under every track."""
    return sorted({r[st] for subjects in bench_routes(wildcards).values() for r in subjects.values() for st in ("render", "bodyfit")})


# ---- try-on edits ----

def _tryon_section(wildcards):
    """The `tryon` section with only this edit: adding or changing another edit reruns nothing."""
    section = resolved("tryon", subject_of(wildcards))
    edits = section.get("edits") or {}
    if wildcards.edit not in edits:
        raise WorkflowError(f"tryon.edits: no edit {wildcards.edit!r} (known: {', '.join(sorted(edits)) or 'none'})")
    return {**section, "edits": {wildcards.edit: edits[wildcards.edit]}}


def tryon_json(wildcards, output):
    """The edit's config as JSON (untracked; `tryon_digest` is tracked)."""
    return StageJSON(json.dumps(_tryon_section(wildcards), sort_keys=True))


def tryon_digest(wildcards):
    """Tracked: this edit's settings and those of the stages the edit reads."""
    others = digests("boothavatar", "nerf", "body", "diffusion", "render")(wildcards)
    return f"tryon:{settings.digest(_tryon_section(wildcards))} {others}"


# ---- ablation variants, evaluation, tables ----

def routed(stage):
    """Input function: `stage`'s output for the wildcards' subject under their variant (the
    default output when the variant leaves that stage and everything upstream alone)."""
    return lambda wc: variant_plan.stage_path(config, stage, wc.subject, wc.variant)


def variant_routes(wildcards):
    return json.dumps({st: variant_plan.stage_path(config, st, wildcards.subject, wildcards.variant) for st in variant_plan.STAGES})


def avatar_report(folder, subcategory="{subject}"):
    """The finished avatar's folder, with its summary, loss curves and turntable in the report (the
    caption path is relative to the rule files)."""
    return report(directory(folder), patterns=["{name,summary|loss_curves}.png", "{name,turntable}.mp4"],
                  caption="../report/summary.rst", category="Avatar", subcategory=subcategory, labels={"file": "{name}"})


def table_subjects(wildcards):
    """A tables/<set> target's subjects: a bench.sets name, or one subject."""
    sets = settings.bench_config(config).sets
    if wildcards.table_set in sets:
        return sets[wildcards.table_set]
    if wildcards.table_set in CONFIGURED:
        return [wildcards.table_set]
    raise WorkflowError(f"tables/{wildcards.table_set}: neither a set under bench.sets nor a subject; "
                        f"known sets: {sorted(sets)}")


def table_inputs(wildcards):
    return [f"variants/{v}/{s}.json" for v in settings.table_variants(config) for s in table_subjects(wildcards)]


def stage_runs(wildcards):
    plan = variant_plan.plan(config, tuple(table_subjects(wildcards)), settings.table_variants(config))
    return json.dumps([plan[k] for k in ("stage_runs_shared", "stage_runs_unshared")])


def table_backends(wildcards):
    return json.dumps({s: settings.stage_config(config, "diffusion", s).base_model for s in table_subjects(wildcards)})


# ---- motions and videos that drive the avatar ----

MOTION_FORMATS = (".bvh", ".npz", ".json")
VIDEO_FORMATS = (".mp4", ".mov", ".webm")


def motion_file(wildcards):
    """The motion's file (a list, empty for the built-in walk): a subject's own before the shared ones."""
    for folder in (ROOT / PATHS.data / wildcards.subject / "motions", ROOT / PATHS.data / "motions"):
        for ext in MOTION_FORMATS:
            if (folder / f"{wildcards.motion}{ext}").is_file():
                return [str(folder / f"{wildcards.motion}{ext}")]
    if wildcards.motion == "walk":
        return []
    raise WorkflowError(f"motion {wildcards.motion!r}: no data/{wildcards.subject}/motions/{wildcards.motion}.(bvh|npz|json)"
                        f" nor data/motions/{wildcards.motion}.*, and not the built-in 'walk'")


def reenact_video(wildcards):
    """The user's video file, or for a synthetic subject without one, its synthetic walking video's folder."""
    for ext in VIDEO_FORMATS:
        path = ROOT / PATHS.data / wildcards.subject / "videos" / f"{wildcards.video}{ext}"
        if path.is_file():
            return [str(path)]
    name = synth_name(wildcards.subject)
    if name:
        return [f"data/synth_video/{name}/{wildcards.video}"]
    raise WorkflowError(f"reenact: no data/{wildcards.subject}/videos/{wildcards.video}.(mp4|mov|webm)")


def video_args(wildcards, input):
    """The entry point's video arguments: a file, or a synthetic video's folder (video + truth)."""
    path = input.video[0]
    if Path(path).is_dir() or not Path(path).suffix:
        return f"--video {path}/video.mp4 --truth {path}/truth.json"
    return f"--video {path}"
