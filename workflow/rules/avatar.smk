# Stage 2: BoothAvatar and the finished avatar (the album body fit they start from: body.smk).
#   boothavatar/<subject>/  canonical NeRF (avatar.safetensors + .json), loss_log.json/.csv + loss_curves.png, album fit report, validation renders
#   avatar/<subject>/       the deliverable: NeRF, 4 GT-protocol views + masks, turntable.mp4, avatar.glb, avatar_rigged.glb (textured),
#                           avatar.vrm, avatar.obj, index.html (the offline page), summary.png, evaluation.json, coverage.json


rule boothavatar:
    input:
        prep="prep/{subject}",
        bodyfit="bodyfit/{subject}",
        controlbooth="controlbooth/{subject}",
    output:
        directory("boothavatar/{subject}"),
    params:
        cfg=stage_json("boothavatar"),
        nerf=stage_json("boothavatar", "nerf"),
        body=stage_json("boothavatar", "body"),
        backend=stage_json("boothavatar", "diffusion"),
        digest=digests("boothavatar"),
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


rule avatar:
    input:
        avatar="boothavatar/{subject}",
        prep="prep/{subject}",
        bodyfit="bodyfit/{subject}",
        controlbooth="controlbooth/{subject}",
        album=synth_album,
    output:
        avatar_report("avatar/{subject}"),
    params:
        cfg=stage_json("avatar"),
        device=torch_device,
        nerf=stage_json("avatar", "nerf"),
        body=stage_json("avatar", "body"),
        evaluate=stage_json("avatar", "evaluate"),
        digest=digests("avatar"),
        album=album,
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/avatar/{subject}.log",
    benchmark:
        "benchmarks/avatar/{subject}.tsv"
    threads: 2
    resources:
        mem_mb=8000,
    shell:
        "python -m pfavatar.entry.avatar --params {params.cfg:q} --nerf {params.nerf:q} --body {params.body:q}"
        " --avatar {input.avatar} --prep {input.prep} --bodyfit {input.bodyfit} --controlbooth {input.controlbooth} --album {params.album:q}"
        " --evaluate {params.evaluate:q} --device {params.device} --threads {threads} --out {output} --log {log}"
