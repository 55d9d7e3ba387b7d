"""Resolve the workflow config for one subject and section: defaults <- profile <- subject <- variant.

`config/config.yaml` holds a top-level section per block of settings (the defaults: `pfavatar.sections`),
`profiles` (named bundles of section overrides, e.g. the small fast "demo" profile), `subjects`
(album path, class word, attributes, profile, per-section overrides), `bench` (benchmark sets of
subjects) and `variants` (named ablation overlays, applied last).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from annotated_types import Interval

import yaml

from pfavatar.config import deep_merge, from_dict
from pfavatar.errors import ConfigError
from pfavatar.names import SAFE_NAME, check_subject_name
from pfavatar.sections import SECTIONS, section_class
from pfavatar.stages import variant_sections

RESERVED = {"subjects", "profiles", "paths", "bench", "variants"}
# The sections a variant may change (derived from the stage table): those of the stages it runs
# again. Preprocessing, the synthetic album, the body model (the CPPL prior skeletons and ControlBooth
# read it as written), try-on, animate and reenact are the same for every variant.
VARIANT_SECTIONS = variant_sections()


@dataclass(frozen=True)
class SubjectConfig:
    """Per-subject settings; `album` is relative to the repository root."""

    album: str = ""
    class_word: str = "person"
    attributes: tuple[str, ...] = ()
    profile: str = ""
    height_m: Annotated[float, Interval(ge=0, le=2.6)] = 0.0  # the person's stature (m), held by the body fit; 0 = unknown
    overrides: dict[str, Any] = field(default_factory=dict)


# Subject facts that are section settings: where each lands (defaults <- profile <- these <- overrides).
SUBJECT_FACTS = {"height_m": ("bodyfit", "height_m")}
# Sub-sections resolved over another section: (section, key) -> the base section. Reenact's per-frame
# body fit is the album body fit with reenact's `fit` keys on top.
INHERITS = {("reenact", "fit"): "bodyfit"}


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
    for section in sub.overrides:
        if section not in SECTIONS:
            raise ConfigError(f"subjects.{subject}.overrides.{section}: unknown section")
    return sub


def album_path(config: dict, subject: str, root: Path) -> Path:
    """The subject's album folder; "{results}" in the path stands for paths.results
    (synthetic albums are generated there)."""
    sub = subject_config(config, subject)
    paths = from_dict(PathsConfig, config.get("paths"), prefix="paths")
    raw = (sub.album or f"{paths.data}/{subject}/images").replace("{results}", paths.results)
    return (root / raw).resolve()


def variant_overlay(config: dict, variant: str, subject: str | None = None) -> dict:
    """{section: overrides} of a named variant for a subject: its sections, then those under
    its `profiles.<the subject's profile>` (a setting that depends on the profile's scale)."""
    variants = config.get("variants") or {}
    if variant not in variants:
        raise ConfigError(f"variants: unknown variant {variant!r}; known: {sorted(variants)}")
    raw = dict(variants[variant] or {})
    by_profile = raw.pop("profiles", None) or {}
    for name, section in (("", raw), *((f"profiles.{p}.", v or {}) for p, v in by_profile.items())):
        for key in section:
            if key not in VARIANT_SECTIONS:
                raise ConfigError(f"variants.{variant}.{name}{key}: a variant may change only {', '.join(VARIANT_SECTIONS)}")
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
    """The merged raw dict of a section (defaults <- profile <- subject facts and overrides <- variant),
    with the sub-sections it inherits (INHERITS) resolved over their base section."""
    if stage not in SECTIONS:
        raise ConfigError(f"unknown config section {stage!r}")
    merged = dict(config.get(stage) or {})
    if subject is not None:
        merged = _subject_layers(config, stage, subject, merged)
    if variant is not None:
        merged = deep_merge(merged, variant_overlay(config, variant, subject).get(stage))
    for (section, key), base in INHERITS.items():
        if section == stage:
            merged[key] = deep_merge(stage_dict(config, base, subject, variant), merged.get(key))
    return merged


def _subject_layers(config: dict, stage: str, subject: str, merged: dict) -> dict:
    """`merged` <- the subject's profile <- its facts (SUBJECT_FACTS) <- its overrides."""
    sub = subject_config(config, subject)
    if sub.profile:
        profile = config["profiles"][sub.profile] or {}
        for key in profile:
            if key not in SECTIONS:
                raise ConfigError(f"profiles.{sub.profile}.{key}: unknown section")
        merged = deep_merge(merged, profile.get(stage))
    for fact, (target, *keys) in SUBJECT_FACTS.items():
        value = getattr(sub, fact)
        if target == stage and value:
            for key in reversed(keys):
                value = {key: value}
            merged = deep_merge(merged, value)
    return deep_merge(merged, sub.overrides.get(stage))


def stage_config(config: dict, stage: str, subject: str | None = None, variant: str | None = None):
    """The typed, validated config of `stage` for `subject` (under a named variant)."""
    return from_dict(section_class(stage), stage_dict(config, stage, subject, variant), prefix=stage)


def validate(config: dict) -> None:
    """Check the whole config: unknown top-level sections, every section for every subject."""
    for key in config:
        if key not in SECTIONS and key not in RESERVED:
            raise ConfigError(f"unknown top-level config section {key!r}")
    from_dict(PathsConfig, config.get("paths"), prefix="paths")
    bench_config(config)
    for section in SECTIONS:
        stage_config(config, section)
    variants = variant_names(config)
    for subject in config.get("subjects") or {}:
        for section in SECTIONS:
            stage_config(config, section, subject)
        for variant in variants:
            for section in VARIANT_SECTIONS:
                stage_config(config, section, subject, variant)


def load_yaml(path: str | Path) -> dict:
    """A YAML config file (config/config.yaml, an overlay) as a mapping, outside Snakemake."""
    path = Path(path)
    try:
        with open(path) as fh:
            data = yaml.safe_load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: config file not found") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping")
    return data
