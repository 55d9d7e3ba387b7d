"""The whole chain at SD 1.5 size on CPU: `avatar/realsize` with the random-sd15 backend
(profile realsize_smoke: bf16 autocast, gradient checkpointing, LoRA written and read back by
diffusers pipelines). Minutes, not seconds: CI runs it in its own `-m slow` step."""

import json
import shutil

import pytest
from safetensors import safe_open

from pfavatar.io.loss_log import read_loss_log
from support import run_snakemake


@pytest.mark.slow
def test_realsize_chain_runs_end_to_end(tmp_path):
    results = tmp_path / "results"
    try:
        run_snakemake(results, ["avatar/realsize"])
    finally:
        # the random SD 1.5-size weights (5.4 GB) are rebuilt by any later run: pytest keeps its last three
        # temporary folders, which would otherwise hold 16 GB of them
        shutil.rmtree(results / "cache", ignore_errors=True)
    cb = results / "controlbooth" / "realsize"
    manifest = json.loads((cb / "manifest.json").read_text())
    assert manifest["backend"]["base_model"] == "random-sd15" and manifest["backend"]["mixed_precision"] == "bf16"
    assert (cb / "samples.png").exists()  # the sample grid: the LoRA file loaded into a diffusers pipeline
    with safe_open(cb / "pytorch_lora_weights.safetensors", "pt") as f:
        shapes = {k: tuple(f.get_slice(k).get_shape()) for k in f.keys()}
        trained = f.get_tensor("unet.up_blocks.3.attentions.2.transformer_blocks.0.attn2.to_v.lora.up.weight")
    assert trained.abs().max() > 0  # zero-initialized: the gradient crossed the checkpointed blocks
    # SD 1.5's widths: rank-16 adapters on 320-channel attention and 768-wide text projections
    assert shapes["unet.down_blocks.0.attentions.0.transformer_blocks.0.attn1.to_q.lora.down.weight"] == (16, 320)
    assert shapes["text_encoder.encoder.layers.0.self_attn.q_proj.lora_linear_layer.down.weight"] == (16, 768)
    ba = json.loads((results / "boothavatar" / "realsize" / "manifest.json").read_text())
    assert ba["sds"] and ba["steps"] == 3 and ba["skipped_steps"] == 0
    history = read_loss_log(results / "boothavatar" / "realsize")
    assert all(row["sds_grad"] > 0 for row in history)  # the real UNet's gradient reached the field
    assert {row["res"] for row in history} == {32, 64}
    avatar = results / "avatar" / "realsize"
    assert (avatar / "avatar.glb").exists() and (avatar / "views" / "rgb_000.png").exists()
