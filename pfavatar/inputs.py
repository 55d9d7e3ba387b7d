"""Where the rules' inputs come from, as plain functions of the workflow config.

The workflow's input functions (workflow/common.smk) are thin wrappers of these: a subject's
album, its synthetic album, the prior set it trains with, the subjects and routes of benchmark
sets and tables, the motion or video that drives an avatar. Errors are `InputError`s naming the
missing file or config key; paths are relative to results/ unless they point into the repository.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from pfavatar import variants, workflow_config
from pfavatar.diffusion.priors import BODY_POSES, body_poses_folder, prior_set_name
from pfavatar.errors import InputError
from pfavatar.io.photos import list_album
from pfavatar.names import SAFE_NAME
from pfavatar.tracking import digest

MOTION_FORMATS = (".bvh", ".npz", ".json")
VIDEO_FORMATS = (".mp4", ".mov", ".webm")


class Inputs:
    """The config's subjects, albums and prior sets; `root` is the repository, `results` paths.results."""

    def __init__(self, config: dict, root: Path, results: Path):
        self.config, self.root, self.results = config, Path(root), Path(results)
        self.paths = workflow_config.PathsConfig(**(config.get("paths") or {}))
        self.configured = set(config.get("subjects") or {})
        self.variants = workflow_config.variant_names(config)
        self._announced: set[str] = set()
        self.prior_sets = self._prior_sets()

    # ---- subjects and albums ----

    def album(self, subject: str) -> Path:
        """The subject's album folder. A folder <paths.data>/<subject>/images is a subject even
        without a config entry (defaults apply; said once per run)."""
        path = workflow_config.album_path(self.config, subject, self.root)
        if subject not in self.configured and subject not in self._announced:
            self._announced.add(subject)
            if not path.is_dir():
                raise InputError(
                    f"{subject}: no album folder {path} and no subjects.{subject} entry in config/config.yaml. "
                    f"Put the photos in {self.paths.data}/{subject}/images/, or add the subject under subjects: with its album path"
                )
            print(
                f"pfavatar: subject {subject!r} has no entry in config/config.yaml; using the defaults "
                f"(class word 'person', no attributes, the default models) for {path}. To change them, add "
                f"under subjects:  {subject}: {{class_word: woman, attributes: [], profile: demo}}",
                file=sys.stderr,
            )
        return path

    def synth_name(self, subject: str) -> str | None:
        """The synthetic album name of a subject whose album is under data/synth/<name>/, else None."""
        path = workflow_config.album_path(self.config, subject, self.root)
        synth_root = self.results / "data" / "synth"
        if path.is_relative_to(synth_root) and path != synth_root:
            return path.relative_to(synth_root).parts[0]
        return None

    def synth_album(self, subject: str) -> list[str]:
        """The synth rule's output when the subject's album is synthetic, else nothing."""
        name = self.synth_name(subject)
        return [f"data/synth/{name}"] if name else []

    def album_state(self, subject: str) -> str:
        """A digest of the album's file names, sizes and times, so an added, removed or edited photo
        reruns ingest (listing the files as inputs would break on names that look like wildcards).
        A synthetic album is the synth rule's output instead."""
        if self.synth_name(subject):
            return "album: synthetic"
        folder = self.album(subject)
        files = list_album(folder) if folder.is_dir() else []
        stamp = [(str(p.relative_to(folder)), p.stat().st_size, p.stat().st_mtime_ns) for p in files]
        return f"album:{digest(stamp)} ({len(files)} files)"

    def captions_file(self, subject: str) -> list[str]:
        """The optional per-image captions file next to the album folder."""
        path = self.album(subject).parent / workflow_config.stage_config(self.config, "captions", subject).file
        return [str(path)] if path.is_file() else []

    def subject_words(self, subject: str) -> str:
        """What captions read from the subject entry: its class word and attributes, as JSON."""
        sub = workflow_config.subject_config(self.config, subject)
        return json.dumps({"class_word": sub.class_word, "attributes": list(sub.attributes)})

    def album_folders(self) -> list[str]:
        """Subjects that exist as <paths.data>/<subject>/images without a config entry."""
        data = self.root / self.paths.data
        if not data.is_dir():
            return []
        return [p.name for p in sorted(data.iterdir())
                if (p / "images").is_dir() and p.name not in self.configured and SAFE_NAME.match(p.name)]

    # ---- prior sets (stage 1) ----

    def prior_set(self, subject: str, variant: str | None = None) -> str:
        """Name of the prior set a subject (under a variant) trains with: class word + prior, backend
        and body settings. The body is the global `body` section, the one rule prior_poses draws with."""
        def cfg(section, *who):
            return workflow_config.stage_config(self.config, section, *who)
        return prior_set_name(cfg("priors", subject, variant), cfg("diffusion", subject, variant),
                              workflow_config.subject_config(self.config, subject).class_word,
                              cfg("controlbooth", subject, variant).pose_conditioning, cfg("body"))

    def _prior_sets(self) -> dict[str, tuple[str, str | None]]:
        """prior set name -> the first (subject, variant) that uses it (its settings define the set),
        over every configured subject under every variant and every unconfigured album folder."""
        sets: dict[str, tuple[str, str | None]] = {}
        for subject in self.config.get("subjects") or {}:
            for variant in (None, *self.variants):
                sets.setdefault(self.prior_set(subject, variant), (subject, variant))
        for subject in self.album_folders():
            sets.setdefault(self.prior_set(subject), (subject, None))
        return sets

    def subject_priors(self, subject: str, variant: str | None) -> list[str]:
        """The prior set a subject's ControlBooth reads (none with lambda_cppl 0)."""
        if workflow_config.stage_config(self.config, "controlbooth", subject, variant).lambda_cppl <= 0:
            return []
        name = self.prior_set(subject, variant)
        self.prior_sets.setdefault(name, (subject, variant))  # a set first met while the DAG is built
        return [f"priors/{name}"]

    def prior_subject(self, prior_set: str) -> tuple[str, str | None]:
        """(subject, variant) whose settings define the prior set."""
        if prior_set not in self.prior_sets:
            raise InputError(
                f"priors/{prior_set}: this prior set belongs to no subject's current settings "
                f"(prior sets are named by class word and settings hash). Build priors through a subject's "
                f"target instead, e.g. controlbooth/<subject>; the current sets are {sorted(self.prior_sets)}"
            )
        return self.prior_sets[prior_set]

    def prior_pose_maps(self, prior_set: str) -> str:
        """The skeleton-map folder: the prior_poses output (priors.poses: body, n = num_images,
        size = resolution, seed = seed) or the user's folder (relative to results/)."""
        cfg = workflow_config.stage_config(self.config, "priors", *self.prior_subject(prior_set))
        return body_poses_folder(cfg) if cfg.poses == BODY_POSES else cfg.poses

    # ---- benchmark sets and tables ----

    def route(self, stage: str, subject: str, variant: str | None) -> str:
        """A variant stage's output for the subject under the variant (the default one where shared)."""
        return variants.stage_path(self.config, stage, subject, variant)

    def routes(self, subject: str, variant: str | None) -> dict[str, str]:
        return variants.routes(self.config, subject, variant)

    def bench_subjects(self, bench_set: str) -> tuple[str, ...]:
        sets = workflow_config.bench_config(self.config).sets
        if bench_set not in sets:
            raise InputError(f"bench/{bench_set}: no such set under bench.sets; known: {sorted(sets)}")
        return sets[bench_set]

    def bench_routes(self, bench_set: str) -> dict[str, dict[str, dict[str, str]]]:
        """{track: {subject: {stage: output folder}}} of a benchmark set (config `bench.tracks`; none:
        one unnamed track, the default run)."""
        tracks = workflow_config.bench_config(self.config).tracks or (None,)
        return {t or "": {s: self.routes(s, t) for s in self.bench_subjects(bench_set)} for t in tracks}

    def bench_inputs(self, bench_set: str) -> list[str]:
        """The finished avatar and body fit of every subject under every track."""
        return sorted({r[st] for subjects in self.bench_routes(bench_set).values()
                       for r in subjects.values() for st in ("avatar", "bodyfit")})

    def table_subjects(self, table_set: str) -> tuple[str, ...]:
        """A tables/<set> target's subjects: a bench.sets name, or one subject."""
        sets = workflow_config.bench_config(self.config).sets
        if table_set in sets:
            return sets[table_set]
        if table_set in self.configured:
            return (table_set,)
        raise InputError(f"tables/{table_set}: neither a set under bench.sets nor a subject; known sets: {sorted(sets)}")

    def table_inputs(self, table_set: str) -> list[str]:
        return [f"variants/{v}/{s}.json" for v in workflow_config.table_variants(self.config) for s in self.table_subjects(table_set)]

    def stage_runs(self, table_set: str) -> list[int]:
        """[stage runs with sharing, without] of a table set's variants."""
        plan = variants.plan(self.config, self.table_subjects(table_set), workflow_config.table_variants(self.config))
        return [plan["stage_runs_shared"], plan["stage_runs_unshared"]]

    def table_backends(self, table_set: str) -> dict[str, str]:
        return {s: workflow_config.stage_config(self.config, "diffusion", s).base_model for s in self.table_subjects(table_set)}

    # ---- motions and videos that drive the avatar ----

    def motion_file(self, subject: str, motion: str) -> list[str]:
        """The motion's file (a list, empty for the built-in walk): a subject's own before the shared ones."""
        data = self.root / self.paths.data
        for folder in (data / subject / "motions", data / "motions"):
            for ext in MOTION_FORMATS:
                if (folder / f"{motion}{ext}").is_file():
                    return [str(folder / f"{motion}{ext}")]
        if motion == "walk":
            return []
        raise InputError(f"motion {motion!r}: no data/{subject}/motions/{motion}.(bvh|npz|json)"
                         f" nor data/motions/{motion}.*, and not the built-in 'walk'")

    def reenact_video(self, subject: str, video: str) -> list[str]:
        """The user's video file, or for a synthetic subject without one, its synthetic walking video's folder."""
        for ext in VIDEO_FORMATS:
            path = self.root / self.paths.data / subject / "videos" / f"{video}{ext}"
            if path.is_file():
                return [str(path)]
        name = self.synth_name(subject)
        if name:
            return [f"data/synth_video/{name}/{video}"]
        raise InputError(f"reenact: no data/{subject}/videos/{video}.(mp4|mov|webm)")


def video_args(path: str) -> str:
    """The reenact entry point's video arguments: a file, or a synthetic video's folder (video + truth)."""
    if Path(path).is_dir() or not Path(path).suffix:
        return f"--video {path}/video.mp4 --truth {path}/truth.json"
    return f"--video {path}"
