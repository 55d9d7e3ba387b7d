# Run the chain on a SLURM cluster (snakemake-executor-plugin-slurm, installed by `make setup`):
#   snakemake --profile profiles/slurm avatar/<subject>          (one subject)
#   snakemake --profile profiles/slurm bench/synth5              (many subjects at once)
# Fill in the placeholders <...> below. Each rule becomes one SLURM job; the rules that run a
# diffusion model or the NeRF (priors, controlbooth, boothavatar) ask for one GPU.
executor: slurm
jobs: 50                      # SLURM jobs in flight at once
latency-wait: 60              # shared file systems show new files late
retries: 1
rerun-incomplete: true
printshellcmds: true
default-resources:
  slurm_partition: "<cpu-partition>"
  slurm_account: "<account>"
  runtime: 60                 # minutes
  mem_mb: 8000
  cpus_per_task: 2
set-resources:
  priors:
    slurm_partition: "<gpu-partition>"
    gpu: 1
    gpu_model: "<gpu-model, e.g. a100>"
    runtime: 60
    mem_mb: 16000
  controlbooth:
    slurm_partition: "<gpu-partition>"
    gpu: 1
    gpu_model: "<gpu-model, e.g. a100>"
    runtime: 60
    mem_mb: 32000
  boothavatar:
    slurm_partition: "<gpu-partition>"
    gpu: 1
    gpu_model: "<gpu-model, e.g. a100>"
    runtime: 120
    mem_mb: 32000
set-threads:
  bodyfit: 4
  avatar: 4
