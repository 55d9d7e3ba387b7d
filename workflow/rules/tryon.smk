# Try-on: text-guided edits of a finished avatar, each inside one outfit region (config tryon.edits).
#   tryon/<subject>/<edit>/  the edited avatar (like avatar/<subject>/) + views/region_*.png, tryon.json, summary.png

wildcard_constraints:
    edit=SUBJECT,


rule tryon:
    input:
        avatar="boothavatar/{subject}",
        prep="prep/{subject}",
        controlbooth="controlbooth/{subject}",
        album=synth_album,
    output:
        directory("tryon/{subject}/{edit}"),
    params:
        cfg=stage_json("tryon", refine=tryon_edit),
        booth=stage_json("tryon", "boothavatar"),
        nerf=stage_json("tryon", "nerf"),
        body=stage_json("tryon", "body"),
        backend=stage_json("tryon", "diffusion"),
        render=stage_json("tryon", "render"),
        digest=digests("tryon", refine=tryon_edit),
        album=album,
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/tryon/{subject}/{edit}.log",
    benchmark:
        "benchmarks/tryon/{subject}/{edit}.tsv"
    threads: 2
    resources:
        mem_mb=16000,
        gpu=1,
    shell:
        "python -m pfavatar.entry.tryon --params {params.cfg:q} --edit {wildcards.edit} --boothavatar {params.booth:q}"
        " --nerf {params.nerf:q} --body {params.body:q} --backend {params.backend:q} --render {params.render:q}"
        " --avatar {input.avatar} --prep {input.prep} --controlbooth {input.controlbooth} --album {params.album:q}"
        " --work work/tryon/{wildcards.subject}/{wildcards.edit} --threads {threads}"
        " --out {output} --log {log}"
