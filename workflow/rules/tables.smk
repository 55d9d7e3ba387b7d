# The paper's tables over a set: every variant (config `variants:`) of every subject of the set.
#   tables/<set>/  table1..table4 + timing as .md/.csv/.tex, tables.md; <set> = a bench.sets name or one subject


def table_subjects(wildcards):
    sets = settings.bench_config(config).sets
    if wildcards.table_set in sets:
        return sets[wildcards.table_set]
    if wildcards.table_set in (config.get("subjects") or {}):
        return [wildcards.table_set]
    raise WorkflowError(f"tables/{wildcards.table_set}: neither a set under bench.sets nor a subject; "
                        f"known sets: {sorted(sets)}")


rule tables:
    input:
        lambda wc: [f"variants/{v}/{s}.json" for v in settings.table_variants(config) for s in table_subjects(wc)],
    output:
        report(directory("tables/{table_set}"), patterns=["{name,table[1-4]|timing}.md"], caption="../report/tables.rst", category="Tables",
               subcategory="{table_set}"),
    params:
        subjects=lambda wc: json.dumps(table_subjects(wc)),
        variants=json.dumps(list(settings.table_variants(config))),
        runs=lambda wc: json.dumps([variant_plan.plan(config, tuple(table_subjects(wc)), settings.table_variants(config))[k]
                                    for k in ("stage_runs_shared", "stage_runs_unshared")]),
        backends=lambda wc: json.dumps({s: settings.stage_config(config, "diffusion", s).base_model for s in table_subjects(wc)}),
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
        "{PY} pfavatar.entry.tables --set {wildcards.table_set} --subjects {params.subjects:q} --variants {params.variants:q}"
        " --backends {params.backends:q} --runs {params.runs:q} --results . --out {output} --log {log}"
