# One machine with one GPU: every core for the CPU stages, and the GPU rules (priors,
# controlbooth, boothavatar declare gpu=1) take turns on the single GPU.
#   snakemake --profile profiles/local-gpu avatar/<subject>
cores: all
resources:
  gpu: 1
printshellcmds: true
rerun-incomplete: true
