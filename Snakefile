# pfavatar workflow. Targets (relative to results/):
#   prep/<subject>          preprocessing: masks, pose maps, head crops, captions, contact sheet
#   data/synth/<name>       a synthetic OOTD album with 3D ground truth
#   controlbooth/<subject>  the personalized diffusion model (stage 1)
#   bodyfit/<subject>       the album body fit: shared shape, per-photo pose and camera
#   avatar/<subject>        the finished avatar (stage 2 and renders)
#   bench/<set>             one table of a benchmark set (config bench.sets): scores, fit accuracy, stage times
#   variants/<variant>/<subject>.json  one ablation variant (config variants:) of a subject, evaluated
#   tables/<set>            the paper's Tables 1-4 over a set (bench.sets or a subject name): every variant
# Run from the repository root: snakemake --cores 2 avatar/demo  (a bare `snakemake` builds avatar/demo)

import os
from pathlib import Path

from pfavatar.page.html import site_index
from pfavatar.report_path import report_from_start_dir

# absolute: the report reads it again after `workdir:` has moved into results/
configfile: os.path.join(workflow.basedir, "config/config.yaml")

report: "workflow/report/workflow.rst"

include: "workflow/common.smk"

# a relative `snakemake --report <path>` is taken from where snakemake was started, not from results/
report_from_start_dir(workflow, Path.cwd())

workdir: str(RESULTS)


onsuccess:
    # results/index.html: every subject built, with its page, thumbnail, figures, and the report
    site_index(RESULTS, f"snakemake --report {PATHS.results}/report.html avatar/<subject>")


rule all:
    default_target: True
    input:
        "avatar/demo",


include: "workflow/rules/body.smk"
include: "workflow/rules/preprocess.smk"
include: "workflow/rules/controlbooth.smk"
include: "workflow/rules/avatar.smk"
include: "workflow/rules/bench.smk"
include: "workflow/rules/tryon.smk"
include: "workflow/rules/evaluate.smk"
include: "workflow/rules/variants.smk"
include: "workflow/rules/tables.smk"
include: "workflow/rules/downstream.smk"
