"""Resolve the workflow config for one subject and stage: defaults <- profile <- subject.

`config/config.yaml` holds a top-level section per stage (the defaults), `profiles` (named
bundles of stage overrides, e.g. the small fast "demo" profile), `subjects` (album path,
class word, attributes, profile, per-stage overrides), `bench` (benchmark sets of subjects)
and `variants` (named ablation overlays, applied last: defaults <- profile <- subject <- variant).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from annotated_types import Interval

from pfavatar.config import SAFE_NAME, check_subject_name, config_hash, deep_merge, from_dict, to_dict
from pfavatar.errors import ConfigError
from pfavatar.stages import STAGES, stage_class

RESERVED = {"subjects", "profiles", "paths", "bench", "variants"}
# Stages a variant may change: everything downstream of preprocessing (a variant shares its
# subject's prep/, body fit inputs and synthetic album).
VARIANT_STAGES = ("diffusion", "priors", "controlbooth", "nerf", "boothavatar", "render", "evaluate")


@dataclass(frozen=True)
class SubjectConfig:
    """Per-subject settings; `album` is relative to the repository root."""

    album: str = ""
    class_word: str = "person"
    attributes: tuple[str, ...] = ()
    profile: str = ""
    height_m: Annotated[float, Interval(ge=0, le=2.6)] = 0.0  # the person's stature (m), held by the body fit; 0 = unknown
    overrides: dict[str, Any] = field(default_factory=dict)


# Subject facts that are stage settings: where each lands (defaults <- profile <- these <- overrides).
SUBJECT_FACTS = {"height_m": ("boothavatar", "album", "fit", "height_m")}


@dataclass(frozen=True)
class PathsConfig:
    results: str = "results"  # where every output goes (relative to the repository root, or absolute)
    data: str = "data"  # where albums of subjects without an album path live: <data>/<subject>/images


@dataclass(frozen=True)
class BenchConfig:
    sets: dict[str, tuple[str, ...]] = field(default_factory=dict)  # benchmark set name -> its subjects (each under subjects:)
    variants: tuple[str, ...] = ()  # the variants tables/<set> runs, in table order (each under variants:); () = all
    tracks: tuple[str, ...] = ()  # the variants bench/<set> and tables/<set> give a row group each (what the body fit is given); () = the default run only


def bench_config(config: dict) -> BenchConfig:
    """The benchmark sets, checked against `subjects` (a set is a folder name and lists real subjects)."""
    bench = from_dict(BenchConfig, config.get("bench"), prefix="bench")
    subjects = config.get("subjects") or {}
    for name, members in bench.sets.items():
        if not SAFE_NAME.match(name):
            raise ConfigError(f"bench.sets: set name {name!r} is not a safe identifier (it names the bench/<set> folder)")
        if not members:
            raise ConfigError(f"bench.sets.{name}: lists no subject")
        for subject in members:
            if subject not in subjects:
                raise ConfigError(f"bench.sets.{name}: {subject!r} is not under subjects:")
        if len(set(members)) != len(members):
            raise ConfigError(f"bench.sets.{name}: lists a subject twice")
    for key in ("variants", "tracks"):
        for variant in getattr(bench, key):
            if variant not in (config.get("variants") or {}):
                raise ConfigError(f"bench.{key}: {variant!r} is not under variants:")
    return bench


def table_variants(config: dict) -> tuple[str, ...]:
    """The variants the tables run: bench.variants (or every variant in config order), then the
    tracks."""
    bench = bench_config(config)
    return tuple(dict.fromkeys((*(bench.variants or variant_names(config)), *bench.tracks)))


def subject_config(config: dict, subject: str) -> SubjectConfig:
    check_subject_name(subject)
    subjects = config.get("subjects") or {}
    raw = subjects.get(subject, {})
    sub = from_dict(SubjectConfig, raw, prefix=f"subjects.{subject}")
    if sub.profile and sub.profile not in (config.get("profiles") or {}):
        raise ConfigError(f"subjects.{subject}.profile: unknown profile {sub.profile!r}")
    for stage in sub.overrides:
        if stage not in STAGES:
            raise ConfigError(f"subjects.{subject}.overrides.{stage}: unknown stage")
    return sub


def album_path(config: dict, subject: str, root: Path) -> Path:
    """The subject's album folder; "{results}" in the path stands for paths.results
    (synthetic albums are generated there)."""
    sub = subject_config(config, subject)
    paths = from_dict(PathsConfig, config.get("paths"), prefix="paths")
    raw = (sub.album or f"{paths.data}/{subject}/images").replace("{results}", paths.results)
    return (root / raw).resolve()


def variant_overlay(config: dict, variant: str, subject: str | None = None) -> dict:
    """{stage: overrides} of a named variant for a subject: its stage sections, then those under
    its `profiles.<the subject's profile>` (a setting that depends on the profile's scale)."""
    variants = config.get("variants") or {}
    if variant not in variants:
        raise ConfigError(f"variants: unknown variant {variant!r}; known: {sorted(variants)}")
    raw = dict(variants[variant] or {})
    by_profile = raw.pop("profiles", None) or {}
    for name, section in (("", raw), *((f"profiles.{p}.", v or {}) for p, v in by_profile.items())):
        for stage in section:
            if stage not in VARIANT_STAGES:
                raise ConfigError(f"variants.{variant}.{name}{stage}: a variant may change only {', '.join(VARIANT_STAGES)}")
    for profile in by_profile:
        if profile not in (config.get("profiles") or {}):
            raise ConfigError(f"variants.{variant}.profiles.{profile}: unknown profile")
    profile = subject_config(config, subject).profile if subject is not None else ""
    return deep_merge(raw, by_profile.get(profile)) if profile in by_profile else raw


def variant_names(config: dict) -> tuple[str, ...]:
    names = tuple(config.get("variants") or {})
    for name in names:
        if not SAFE_NAME.match(name):
            raise ConfigError(f"variants: name {name!r} is not a safe identifier (it names the variants/<variant> folder)")
    return names


def stage_dict(config: dict, stage: str, subject: str | None = None, variant: str | None = None) -> dict:
    """The merged raw dict for a stage (defaults <- profile <- subject overrides <- variant)."""
    if stage not in STAGES:
        raise ConfigError(f"unknown stage {stage!r}")
    merged = dict(config.get(stage) or {})
    if subject is not None:
        sub = subject_config(config, subject)
        if sub.profile:
            profile = config["profiles"][sub.profile] or {}
            for key in profile:
                if key not in STAGES:
                    raise ConfigError(f"profiles.{sub.profile}.{key}: unknown stage")
            merged = deep_merge(merged, profile.get(stage))
        for fact, (target, *keys) in SUBJECT_FACTS.items():
            value = getattr(sub, fact)
            if target == stage and value:
                for key in reversed(keys):
                    value = {key: value}
                merged = deep_merge(merged, value)
        merged = deep_merge(merged, sub.overrides.get(stage))
    if variant is not None:
        merged = deep_merge(merged, variant_overlay(config, variant, subject).get(stage))
    return merged


def stage_config(config: dict, stage: str, subject: str | None = None, variant: str | None = None):
    """The typed, validated config of `stage` for `subject` (under a named variant)."""
    return from_dict(stage_class(stage), stage_dict(config, stage, subject, variant), prefix=stage)


def validate(config: dict) -> None:
    """Check the whole config: unknown top-level sections, every stage for every subject."""
    for key in config:
        if key not in STAGES and key not in RESERVED:
            raise ConfigError(f"unknown top-level config section {key!r}")
    from_dict(PathsConfig, config.get("paths"), prefix="paths")
    bench_config(config)
    for stage in STAGES:
        stage_config(config, stage)
    variants = variant_names(config)
    for subject in config.get("subjects") or {}:
        for stage in STAGES:
            stage_config(config, stage, subject)
        for variant in variants:
            for stage in VARIANT_STAGES:
                stage_config(config, stage, subject, variant)


# Config keys that name files or folders relative to the repository root. The rules run inside
# results/, so the workflow hands them to the stages as absolute paths.
PATH_KEYS: dict[str, tuple[str, ...]] = {
    "diffusion": ("base_model", "controlnet"),
    "body": ("smplx_path",),
    "segment": ("sam_path",),
    "captions": ("model",),
    "evaluate": ("clip_path", "dino_path", "lpips_path"),
}


def anchored(stage: str, raw: dict, root: Path) -> dict:
    """`raw` with its repository-relative paths made absolute (hub ids and "tiny" stay as they are)."""
    out = dict(raw)
    for key in PATH_KEYS.get(stage, ()):
        value = out.get(key)
        if isinstance(value, str) and value and not Path(value).expanduser().is_absolute() and (root / value).exists():
            out[key] = str((root / value).resolve())
    return out


def digest(resolved: Any) -> str:
    """A short, stable digest of a stage's resolved config: what the workflow tracks, so a
    rerun reason stays one line."""
    return config_hash(resolved)[:10]


def flatten(tree: Any, prefix: str) -> dict[str, Any]:
    """Nested mappings -> {"a.b.c": leaf}; lists are leaves, empty mappings have no keys."""
    if not isinstance(tree, dict):
        return {prefix: tree}
    out: dict[str, Any] = {}
    for key, value in tree.items():
        out.update(flatten(value, f"{prefix}.{key}"))
    return out


def config_changes(stage: str, old: dict, new: dict) -> list[str]:
    """What changed between two resolved configs of `stage`, one "key: old -> new" per key.
    Both are typed first, so a default written out explicitly is no change."""
    def typed(raw: dict) -> dict:
        try:
            return to_dict(from_dict(stage_class(stage), raw, prefix=stage))
        except ConfigError:  # a record from an older schema: compare it as written
            return raw

    before, after = flatten(typed(old), stage), flatten(typed(new), stage)
    return [
        f"{key}: {before.get(key, '(unset)')!r} -> {after.get(key, '(unset)')!r}"
        for key in sorted(set(before) | set(after))
        if before.get(key) != after.get(key)
    ]
