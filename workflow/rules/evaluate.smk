# Evaluation (config `evaluate`: CLIP / DINO / LPIPS weights from local folders; unset = n/a).
#   evaluate/samples/<subject>/  stage 1: ControlBooth samples in novel poses (personalized, base) vs the album
#   evaluate/avatar/<subject>/   stage 2: the avatar's renders vs the album and vs the GT views


rule evaluate_samples:
    input:
        controlbooth="controlbooth/{subject}",
        prep="prep/{subject}",
    output:
        directory("evaluate/samples/{subject}"),
    params:
        cfg=stage_json("evaluate_samples"),
        controlbooth=stage_json("evaluate_samples", "controlbooth"),
        backend=stage_json("evaluate_samples", "diffusion"),
        body=stage_json("evaluate_samples", "body"),
        digest=digests("evaluate_samples"),
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/evaluate_samples/{subject}.log",
    benchmark:
        "benchmarks/evaluate_samples/{subject}.tsv"
    threads: 1
    resources:
        mem_mb=8000,
        gpu=1,
    shell:
        "python -m pfavatar.entry.evaluate_samples --params {params.cfg:q} --controlbooth-params {params.controlbooth:q}"
        " --backend {params.backend:q} --body {params.body:q} --controlbooth {input.controlbooth}"
        " --samples {input.prep}/samples.json --data-root . --threads {threads}"
        " --out {output} --log {log}"


rule evaluate_avatar:
    input:
        avatar="avatar/{subject}",
        prep="prep/{subject}",
        album=synth_album,
    output:
        directory("evaluate/avatar/{subject}"),
    params:
        cfg=stage_json("evaluate_avatar"),
        body=stage_json("evaluate_avatar", "body"),
        device=torch_device,
        digest=digests("evaluate_avatar"),
        album=album,
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/evaluate_avatar/{subject}.log",
    benchmark:
        "benchmarks/evaluate_avatar/{subject}.tsv"
    threads: 1
    resources:
        mem_mb=6000,
    shell:
        "python -m pfavatar.entry.evaluate_avatar --params {params.cfg:q} --body {params.body:q} --avatar {input.avatar}"
        " --samples {input.prep}/samples.json --album {params.album:q} --data-root ."
        " --device {params.device} --threads {threads} --out {output} --log {log}"
