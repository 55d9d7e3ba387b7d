# Body model, synthetic OOTD albums and CPPL prior skeletons.
#   data/synth/{name}                  a synthetic album with 3D ground truth (under results/)
#   priors_poses/{n}_{size}_{seed}     skeleton maps of random plausible poses (PNG + JSON per map)


def _body_params(wildcards):
    return json.dumps(settings.stage_dict(config, "body"), sort_keys=True)


def _synth_params(wildcards):
    """The synth config of album {name}: a subject of that name gets its profile/overrides."""
    subject = wildcards.name if wildcards.name in (config.get("subjects") or {}) else None
    return json.dumps(settings.stage_dict(config, "synth", subject), sort_keys=True)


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


rule synth:
    output:
        directory("data/synth/{name}"),
    params:
        cfg=_synth_params,
    log:
        "logs/synth/{name}.log",
    benchmark:
        "benchmarks/synth/{name}.tsv"
    wildcard_constraints:
        name=SUBJECT,
    threads: 1
    resources:
        mem_mb=3000,
    shell:
        "{PY} pfavatar.entry.synth --params {params.cfg:q} --name {wildcards.name} --out {output} "
        "--threads {threads} --log {log}"


rule prior_poses:
    output:
        directory("priors_poses/{n}_{size}_{seed}"),
    params:
        cfg=_body_params,
    log:
        "logs/prior_poses/{n}_{size}_{seed}.log",
    benchmark:
        "benchmarks/prior_poses/{n}_{size}_{seed}.tsv"
    wildcard_constraints:
        n=r"\d+",
        size=r"\d+",
        seed=r"\d+",
    threads: 1
    resources:
        mem_mb=3000,
    shell:
        "{PY} pfavatar.entry.prior_poses --params {params.cfg:q} --n {wildcards.n} --size {wildcards.size} "
        "--seed {wildcards.seed} --out {output} --threads {threads} --log {log}"
