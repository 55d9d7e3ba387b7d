# Benchmark sets (config `bench.sets`): one table over a set's subjects.
#   bench/<set>/  table.md + table.csv: avatar PSNR/SSIM/mask IoU and the body-only baseline's,
#                 body-fit accuracy against the synthetic ground truth, wall time per stage


rule bench:
    input:
        avatar=lambda wc: [f"avatar/{s}" for s in bench_subjects(wc)],
        bodyfit=lambda wc: [f"bodyfit/{s}" for s in bench_subjects(wc)],
    output:
        directory("bench/{bench_set}"),
    params:
        subjects=lambda wc: json.dumps({s: synth_name(s) for s in bench_subjects(wc)}),
    conda:
        "../../envs/pfavatar.yaml"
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
        "python -m pfavatar.entry.bench --set {wildcards.bench_set} --subjects {params.subjects:q} --results ."
        " --out {output} --log {log}"
