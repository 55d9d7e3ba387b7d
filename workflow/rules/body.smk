# Body model, synthetic OOTD albums and CPPL prior skeletons.
#   data/synth/{name}                  a synthetic album with 3D ground truth (under results/)
#   prior_poses/{n}_{size}_{seed}      skeleton maps of random plausible poses (PNG + JSON per map)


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
