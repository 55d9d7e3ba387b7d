# Stage 2: the album body fit, BoothAvatar and the finished avatar.
#   bodyfit/<subject>/      shared body shape + per-photo pose and camera (fit.json), album coverage, fit accuracy on synthetic albums, overlay.png
#   boothavatar/<subject>/  canonical NeRF (avatar.safetensors + .json), loss history + curves, album fit report, validation renders
#   avatar/<subject>/       the deliverable: NeRF, 4 GT-protocol views + masks, turntable.mp4, avatar.glb, avatar_rigged.glb (textured),
#                           avatar.vrm, avatar.obj, index.html (the offline page), summary.png, evaluation.json, coverage.json


rule bodyfit:
    input:
        prep="prep/{subject}",
        album=synth_album,
    output:
        directory("bodyfit/{subject}"),
    params:
        cfg=stage_json("boothavatar", section=("album", "fit")),
        body=stage_json("body"),
        digest=digests("boothavatar", "body", sections={"boothavatar": ("album", "fit")}),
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


rule boothavatar:
    input:
        prep="prep/{subject}",
        bodyfit="bodyfit/{subject}",
        controlbooth="controlbooth/{subject}",
    output:
        directory("boothavatar/{subject}"),
    params:
        cfg=stage_json("boothavatar"),
        nerf=stage_json("nerf"),
        body=stage_json("body"),
        backend=stage_json("diffusion"),
        digest=digests("boothavatar", "nerf", "body", "diffusion"),
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/boothavatar/{subject}.log",
    benchmark:
        "benchmarks/boothavatar/{subject}.tsv"
    threads: 2
    resources:
        mem_mb=16000,
        gpu=1,
    shell:
        "python -m pfavatar.entry.boothavatar --params {params.cfg:q} --nerf {params.nerf:q} --body {params.body:q}"
        " --backend {params.backend:q} --samples {input.prep}/samples.json --fit {input.bodyfit}/fit.json"
        " --controlbooth {input.controlbooth}"
        " --data-root . --work work/{output} --threads {threads}"
        " --out {output} --log {log}"


rule render:
    input:
        avatar="boothavatar/{subject}",
        prep="prep/{subject}",
        bodyfit="bodyfit/{subject}",
        controlbooth="controlbooth/{subject}",
        album=synth_album,
    output:
        avatar_report("avatar/{subject}"),
    params:
        cfg=stage_json("render"),
        device=torch_device,
        nerf=stage_json("nerf"),
        body=stage_json("body"),
        evaluate=stage_json("evaluate"),
        digest=digests("render", "nerf", "body", "evaluate"),
        album=album,
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/render/{subject}.log",
    benchmark:
        "benchmarks/render/{subject}.tsv"
    threads: 2
    resources:
        mem_mb=8000,
    shell:
        "python -m pfavatar.entry.render --params {params.cfg:q} --nerf {params.nerf:q} --body {params.body:q}"
        " --avatar {input.avatar} --prep {input.prep} --bodyfit {input.bodyfit} --controlbooth {input.controlbooth} --album {params.album:q}"
        " --evaluate {params.evaluate:q} --device {params.device} --threads {threads} --out {output} --log {log}"
