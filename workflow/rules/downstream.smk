# Beside the chain: the finished avatar animated, made to follow a video, and rigged.
#   animate/<subject>/<motion>/   video.mp4 + frames of the avatar performing a motion: `walk` (Anny's walk cycle) or
#                                 data/<subject>/motions/<motion>.{bvh,npz,json} (else data/motions/<motion>.*)
#   reenact/<subject>/<video>/    the avatar following data/<subject>/videos/<video>.{mp4,mov,webm}: avatar.mp4,
#                                 side_by_side.mp4, poses.json (+ accuracy.json for a synthetic subject's video)
#   data/synth_video/<album>/<video>/  a synthetic album's subject walking, video.mp4 + truth.json (true poses)

wildcard_constraints:
    motion=SUBJECT,
    video=SUBJECT,


rule animate:
    input:
        avatar="avatar/{subject}",
        motion=motion_file,
    output:
        directory("animate/{subject}/{motion}"),
    params:
        cfg=stage_json("animate"),
        nerf=stage_json("animate", "nerf"),
        device=torch_device,
        body=stage_json("animate", "body"),
        digest=digests("animate"),
        spec=lambda wc, input: input.motion[0] if input.motion else "walk",
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/animate/{subject}/{motion}.log",
    benchmark:
        "benchmarks/animate/{subject}/{motion}.tsv"
    threads: 2
    resources:
        mem_mb=4000,
        gpu=1,
    shell:
        "python -m pfavatar.entry.animate --params {params.cfg:q} --nerf {params.nerf:q} --body {params.body:q}"
        " --avatar {input.avatar} --motion {params.spec:q} --device {params.device} --threads {threads} --out {output} --log {log}"


rule synth_video:
    input:
        album="data/synth/{name}",
    output:
        directory("data/synth_video/{name}/{video}"),
    params:
        cfg=stage_json("synth_video", subject=synth_subject),
        digest=digests("synth_video", subject=synth_subject),
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/synth_video/{name}/{video}.log",
    benchmark:
        "benchmarks/synth_video/{name}/{video}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    shell:
        "python -m pfavatar.entry.synth_video --params {params.cfg:q} --album {input.album} --threads {threads} --out {output} --log {log}"


rule reenact:
    input:
        avatar="avatar/{subject}",
        video=reenact_video,
    output:
        directory("reenact/{subject}/{video}"),
    params:
        cfg=stage_json("reenact"),
        nerf=stage_json("reenact", "nerf"),
        device=torch_device,
        body=stage_json("reenact", "body"),
        digest=digests("reenact"),
        video=video_args,
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/reenact/{subject}/{video}.log",
    benchmark:
        "benchmarks/reenact/{subject}/{video}.tsv"
    threads: 2
    resources:
        mem_mb=4000,
        gpu=1,
    shell:
        "python -m pfavatar.entry.reenact --params {params.cfg:q} --nerf {params.nerf:q} --body {params.body:q}"
        " --avatar {input.avatar} {params.video} --device {params.device} --threads {threads} --out {output} --log {log}"
