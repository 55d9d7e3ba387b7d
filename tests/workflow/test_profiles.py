"""The cluster and GPU profiles plan the demo chain with the resources they promise."""

import re

import pytest

from support import ROOT, run_snakemake


def job_resources(out: str, rule: str) -> str:
    block = re.search(rf"^rule {rule}:\n(.*?)(?:\n\n|\Z)", out, re.S | re.M)
    assert block, f"rule {rule} not planned"
    return re.search(r"resources: (.*)", block.group(1)).group(1)


def test_slurm_profile_sends_gpu_rules_to_the_gpu_partition(tmp_path):
    pytest.importorskip("snakemake_executor_plugin_slurm")
    proc = run_snakemake(tmp_path / "results", ["avatar/demo"], flags=("-n", "--profile", str(ROOT / "profiles" / "slurm")))
    out = proc.stdout + proc.stderr
    for rule in ("priors", "controlbooth", "boothavatar"):
        res = job_resources(out, rule)
        assert "gpu=1" in res and "slurm_partition=<gpu-partition>" in res, (rule, res)
    res = job_resources(out, "ingest")
    assert "slurm_partition=<cpu-partition>" in res and "gpu=" not in res


def test_local_gpu_profile_plans_the_chain(tmp_path):
    proc = run_snakemake(tmp_path / "results", ["avatar/demo"], flags=("-n", "--profile", str(ROOT / "profiles" / "local-gpu")))
    out = proc.stdout + proc.stderr
    assert "gpu=1" in job_resources(out, "boothavatar")
    assert "rule avatar:" in out
