# The NeRF library's end-to-end check on a synthetic subject: fit the canonical field
# to the album's 4 ground-truth views -> nerf_fit/<name>/ (checkpoint, views, turntable, GLB, PSNR).


rule nerf_fit:
    input:
        "data/synth/{name}",
    output:
        directory("nerf_fit/{name}"),
    params:
        cfg=lambda wc: json.dumps(
            settings.stage_dict(config, "nerf", wc.name if wc.name in (config.get("subjects") or {}) else None),
            sort_keys=True,
        ),
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/nerf_fit/{name}.log",
    benchmark:
        "benchmarks/nerf_fit/{name}.tsv"
    wildcard_constraints:
        name=SUBJECT,
    threads: 2
    resources:
        mem_mb=4000,
        gpu=1,
    shell:
        "python -m pfavatar.entry.nerf_fit --params {params.cfg:q} --album {input} --out {output} --log {log}"
