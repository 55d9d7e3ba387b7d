# Try-on: text-guided edits of a finished avatar, each inside one outfit region (config tryon.edits).
#   tryon/<subject>/<edit>/  the edited avatar (like avatar/<subject>/) + views/region_*.png, tryon.json, summary.png

wildcard_constraints:
    edit=SUBJECT,


def tryon_params(wildcards):
    """The `tryon` section with only this edit: adding or changing another edit reruns nothing here."""
    section = settings.stage_dict(config, "tryon", wildcards.subject)
    edits = section.get("edits") or {}
    if wildcards.edit not in edits:
        raise WorkflowError(f"tryon.edits: no edit {wildcards.edit!r} (known: {', '.join(sorted(edits)) or 'none'})")
    return json.dumps({**section, "edits": {wildcards.edit: edits[wildcards.edit]}}, sort_keys=True)


rule tryon:
    input:
        avatar="boothavatar/{subject}",
        prep="prep/{subject}",
        controlbooth="controlbooth/{subject}",
        album=synth_album,
    output:
        directory("tryon/{subject}/{edit}"),
    params:
        cfg=tryon_params,
        booth=stage_params("boothavatar"),
        nerf=stage_params("nerf"),
        body=stage_params("body"),
        backend=stage_params("diffusion"),
        render=stage_params("render"),
        album=album,
        root=str(ROOT),
    log:
        "logs/tryon/{subject}/{edit}.log",
    benchmark:
        "benchmarks/tryon/{subject}/{edit}.tsv"
    threads: 2
    resources:
        mem_mb=16000,
        gpu=1,
    shell:
        "{PY} pfavatar.entry.tryon --params {params.cfg:q} --edit {wildcards.edit} --boothavatar {params.booth:q}"
        " --nerf {params.nerf:q} --body {params.body:q} --backend {params.backend:q} --render {params.render:q}"
        " --avatar {input.avatar} --prep {input.prep} --controlbooth {input.controlbooth} --album {params.album:q}"
        " --root {params.root:q} --work work/tryon/{wildcards.subject}/{wildcards.edit} --threads {threads}"
        " --out {output} --log {log}"
