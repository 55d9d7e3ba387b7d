# Benchmark sets (config `bench.sets`): one table over a set's subjects.
#   bench/<set>/  table.md + table.csv, a row group per track (`bench.tracks`: what the body fit is given):
#                 avatar PSNR/SSIM/LPIPS/mask IoU and the untextured body's, the gain, body-fit accuracy
#                 against the synthetic ground truth, wall time per stage


rule bench:
    input:
        bench_inputs,
    output:
        directory("bench/{bench_set}"),
    params:
        subjects=bench_subjects,
        tracks=bench_routes,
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
        "python -m pfavatar.entry.bench --set {wildcards.bench_set} --subjects {params.subjects:q} --tracks {params.tracks:q} --results ."
        " --out {output} --log {log}"
