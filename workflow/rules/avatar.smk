# Stage 2: the album body fit, BoothAvatar and the finished avatar.
#   bodyfit/<subject>/      shared body shape + per-photo pose and camera (fit.json), fit accuracy on synthetic albums, overlay.png
#   boothavatar/<subject>/  canonical NeRF (avatar.safetensors + .json), loss history + curves, album fit report, validation renders
#   avatar/<subject>/       the deliverable: NeRF, 4 GT-protocol views + masks, turntable.mp4, avatar.glb, summary.png, evaluation.json


def fit_params(wildcards):
    """The `boothavatar.album.fit` section alone: other BoothAvatar edits do not refit."""
    section = settings.stage_dict(config, "boothavatar", wildcards.subject)
    return json.dumps((section.get("album") or {}).get("fit") or {}, sort_keys=True)


def avatar_report(folder, subcategory="{subject}"):
    """The finished avatar's folder, with its summary, loss curves and turntable in the report."""
    return report(directory(folder), patterns=["{name,summary|loss_curves}.png", "{name,turntable}.mp4"],
                  caption="../report/summary.rst", category="Avatar", subcategory=subcategory, labels={"file": "{name}"})


rule bodyfit:
    input:
        prep="prep/{subject}",
        album=synth_album,
    output:
        directory("bodyfit/{subject}"),
    params:
        cfg=fit_params,
        body=stage_params("body"),
        album=album,
    log:
        "logs/bodyfit/{subject}.log",
    benchmark:
        "benchmarks/bodyfit/{subject}.tsv"
    threads: 2
    resources:
        mem_mb=4000,
    shell:
        "{PY} pfavatar.entry.bodyfit --params {params.cfg:q} --body {params.body:q} --samples {input.prep}/samples.json"
        " --data-root . --album {params.album:q} --threads {threads} --out {output} --log {log}"


rule boothavatar:
    input:
        prep="prep/{subject}",
        bodyfit="bodyfit/{subject}",
        controlbooth="controlbooth/{subject}",
    output:
        directory("boothavatar/{subject}"),
    params:
        cfg=stage_params("boothavatar"),
        nerf=stage_params("nerf"),
        body=stage_params("body"),
        backend=stage_params("diffusion"),
        root=str(ROOT),
    log:
        "logs/boothavatar/{subject}.log",
    benchmark:
        "benchmarks/boothavatar/{subject}.tsv"
    threads: 2
    resources:
        mem_mb=16000,
        gpu=1,
    shell:
        "{PY} pfavatar.entry.boothavatar --params {params.cfg:q} --nerf {params.nerf:q} --body {params.body:q}"
        " --backend {params.backend:q} --samples {input.prep}/samples.json --fit {input.bodyfit}/fit.json"
        " --controlbooth {input.controlbooth}"
        " --data-root . --root {params.root:q} --work work/{output} --threads {threads}"
        " --out {output} --log {log}"


rule render:
    input:
        avatar="boothavatar/{subject}",
        prep="prep/{subject}",
        controlbooth="controlbooth/{subject}",
        album=synth_album,
    output:
        avatar_report("avatar/{subject}"),
    params:
        cfg=stage_params("render"),
        nerf=stage_params("nerf"),
        body=stage_params("body"),
        album=album,
    log:
        "logs/render/{subject}.log",
    benchmark:
        "benchmarks/render/{subject}.tsv"
    threads: 2
    resources:
        mem_mb=8000,
    shell:
        "{PY} pfavatar.entry.render_avatar --params {params.cfg:q} --nerf {params.nerf:q} --body {params.body:q}"
        " --avatar {input.avatar} --prep {input.prep} --controlbooth {input.controlbooth} --album {params.album:q}"
        " --threads {threads} --out {output} --log {log}"
