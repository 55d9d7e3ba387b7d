# Body model: synthetic OOTD albums, CPPL prior skeletons and the album body fit.
#   data/synth/{name}                  a synthetic album with 3D ground truth (under results/)
#   prior_poses/{n}_{size}_{seed}      skeleton maps of random plausible poses (PNG + JSON per map)
#   bodyfit/<subject>/                 shared body shape + per-photo pose and camera (fit.json), album coverage, fit accuracy
#                                      on synthetic albums, overlay.png (config section bodyfit:)


rule synth:
    output:
        directory("data/synth/{name}"),
    params:
        cfg=stage_json("synth", subject=synth_subject),
        digest=digests("synth", subject=synth_subject),
    conda:
        "../../envs/pfavatar.yaml"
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
        "python -m pfavatar.entry.synth --params {params.cfg:q} --name {wildcards.name} --out {output} "
        "--threads {threads} --log {log}"


rule prior_poses:
    output:
        directory("prior_poses/{n}_{size}_{seed}"),
    params:
        cfg=stage_json("prior_poses"),
        digest=digests("prior_poses"),
    conda:
        "../../envs/pfavatar.yaml"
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
        "python -m pfavatar.entry.prior_poses --params {params.cfg:q} --n {wildcards.n} --size {wildcards.size} "
        "--seed {wildcards.seed} --out {output} --threads {threads} --log {log}"


rule bodyfit:
    input:
        prep="prep/{subject}",
        album=synth_album,
    output:
        directory("bodyfit/{subject}"),
    params:
        cfg=stage_json("bodyfit"),
        body=stage_json("bodyfit", "body"),
        digest=digests("bodyfit"),
        album=album,
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/bodyfit/{subject}.log",
    benchmark:
        "benchmarks/bodyfit/{subject}.tsv"
    threads: 2
    resources:
        mem_mb=4000,
    shell:
        "python -m pfavatar.entry.bodyfit --params {params.cfg:q} --body {params.body:q} --samples {input.prep}/samples.json"
        " --data-root . --album {params.album:q} --threads {threads} --out {output} --log {log}"
