# The paper's tables over a set: every variant (config `variants:`) of every subject of the set.
#   tables/<set>/  table1..table4 + timing as .md/.csv/.tex, tables.md; <set> = a bench.sets name or one subject


rule tables:
    input:
        table_inputs,
    output:
        report(directory("tables/{table_set}"), patterns=["{name,table[1-4]|timing}.md"], caption="../report/tables.rst", category="Tables",
               subcategory="{table_set}"),
    params:
        subjects=table_subjects,
        variants=table_variants(),
        tracks=table_tracks(),
        runs=stage_runs,
        backends=table_backends,
    conda:
        "../../envs/pfavatar.yaml"
    log:
        "logs/tables/{table_set}.log",
    benchmark:
        "benchmarks/tables/{table_set}.tsv"
    wildcard_constraints:
        table_set=SUBJECT,
    threads: 1
    resources:
        mem_mb=1000,
    shell:
        "python -m pfavatar.entry.tables --set {wildcards.table_set} --subjects {params.subjects:q} --variants {params.variants:q}"
        " --tracks {params.tracks:q} --backends {params.backends:q} --runs {params.runs:q} --results . --out {output} --log {log}"
