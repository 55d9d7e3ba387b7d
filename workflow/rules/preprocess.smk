# Stage-1 preprocessing: ingest -> segment -> pose -> crops -> captions -> prep/<subject>.


rule ingest:
    input:
        synth_album,
    output:
        directory("ingest/{subject}"),
    params:
        cfg=stage_json("ingest"),
        digest=digests("ingest"),
        album_state=album_state,
        album=album,
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/ingest/{subject}.log",
    benchmark:
        "benchmarks/ingest/{subject}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    shell:
        "python -m pfavatar.entry.ingest --params {params.cfg:q} --album {params.album:q} --out {output} --log {log}"


rule segment:
    input:
        "ingest/{subject}",
    output:
        directory("segment/{subject}"),
    params:
        cfg=stage_json("segment"),
        digest=digests("segment"),
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/segment/{subject}.log",
    benchmark:
        "benchmarks/segment/{subject}.tsv"
    threads: 1
    resources:
        mem_mb=3000,
    shell:
        "python -m pfavatar.entry.segment --params {params.cfg:q} --ingest {input} --out {output} --log {log}"


rule pose:
    input:
        ingest="ingest/{subject}",
        segment="segment/{subject}",
    output:
        directory("pose/{subject}"),
    params:
        cfg=stage_json("pose"),
        digest=digests("pose"),
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/pose/{subject}.log",
    benchmark:
        "benchmarks/pose/{subject}.tsv"
    threads: 1
    resources:
        mem_mb=3000,
    shell:
        "python -m pfavatar.entry.pose --params {params.cfg:q} --ingest {input.ingest} --segment {input.segment}"
        " --out {output} --log {log}"


rule crops:
    input:
        ingest="ingest/{subject}",
        segment="segment/{subject}",
        pose="pose/{subject}",
    output:
        directory("crops/{subject}"),
    params:
        cfg=stage_json("crops"),
        digest=digests("crops"),
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/crops/{subject}.log",
    benchmark:
        "benchmarks/crops/{subject}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    shell:
        "python -m pfavatar.entry.crops --params {params.cfg:q} --ingest {input.ingest} --segment {input.segment}"
        " --pose {input.pose} --out {output} --log {log}"


rule captions:
    input:
        ingest="ingest/{subject}",
        pose="pose/{subject}",
        crops="crops/{subject}",
        overrides=captions_file,
    output:
        "captions/{subject}/captions.json",
    params:
        cfg=stage_json("captions"),
        digest=digests("captions"),
        subject=subject_words,
        overrides=lambda wc, input: input.overrides[0] if input.overrides else "",
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/captions/{subject}.log",
    benchmark:
        "benchmarks/captions/{subject}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    shell:
        "python -m pfavatar.entry.captions --params {params.cfg:q} --subject-params {params.subject:q}"
        " --ingest {input.ingest} --pose {input.pose} --crops {input.crops} --overrides={params.overrides:q}"
        " --out {output} --log {log}"


rule prep:
    input:
        ingest="ingest/{subject}",
        segment="segment/{subject}",
        pose="pose/{subject}",
        crops="crops/{subject}",
        captions="captions/{subject}/captions.json",
    output:
        report(directory("prep/{subject}"), patterns=["{name,contact_sheet}.png"], caption="../report/contact_sheet.rst",
               category="Preprocessing", subcategory="{subject}"),
    params:
        token=caption_token,
        class_word=class_word,
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/prep/{subject}.log",
    benchmark:
        "benchmarks/prep/{subject}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    shell:
        "python -m pfavatar.entry.prep --subject {wildcards.subject} --token {params.token} --class-word {params.class_word:q}"
        " --ingest {input.ingest} --segment {input.segment} --pose {input.pose} --crops {input.crops}"
        " --captions {input.captions} --out {output} --log {log}"
