# Benchmark sets (config `bench.sets`): one table over a set's subjects.
#   bench/<set>/  table.md + table.csv: avatar PSNR/SSIM/mask IoU and the body-only baseline's,
#                 body-fit accuracy against the synthetic ground truth, wall time per stage


def bench_subjects(wildcards):
    sets = settings.bench_config(config).sets
    if wildcards.bench_set not in sets:
        raise WorkflowError(f"bench/{wildcards.bench_set}: no such set under bench.sets; known: {sorted(sets)}")
    return sets[wildcards.bench_set]


rule bench:
    input:
        avatar=lambda wc: [f"avatar/{s}" for s in bench_subjects(wc)],
        bodyfit=lambda wc: [f"bodyfit/{s}" for s in bench_subjects(wc)],
    output:
        directory("bench/{bench_set}"),
    params:
        subjects=lambda wc: json.dumps({s: synth_name(s) for s in bench_subjects(wc)}),
    log:
        "logs/bench/{bench_set}.log",
    benchmark:
        "benchmarks/bench/{bench_set}.tsv"
    wildcard_constraints:
        bench_set=SUBJECT,
    threads: 1
    resources:
        mem_mb=1000,
    shell:
        "{PY} pfavatar.entry.bench --set {wildcards.bench_set} --subjects {params.subjects:q} --results ."
        " --out {output} --log {log}"
