"""ControlBooth training on the tiny backend: the loss, the batch, frozen parts, LoRA files, resume."""

from dataclasses import replace

import pytest
import torch

from cb_support import CFG, eval_loss, fixed_batch, make
from pfavatar.diffusion.backends import load_components, resolve_source
from pfavatar.diffusion.cppl import split_loss


def test_loss_on_fixed_album_goes_down(backend, album_json, prior_dir):
    tr = make(backend, album_json, prior_dir, max_steps=40, batch_size=2, learning_rate=1e-2, text_encoder_lr=1e-2)
    batches = [fixed_batch(tr, s) for s in range(6)]
    before = eval_loss(tr, batches)
    tr.train()
    after = eval_loss(tr, batches)
    assert tr.step == 40 and len(tr.history) == 40
    assert after < 0.96 * before, (before, after)


def test_frozen_modules_bit_identical_and_lora_trained(backend, album_json, prior_dir):
    tr = make(backend, album_json, prior_dir)
    tr.train()
    fresh = load_components(backend)
    for name in ("controlnet", "vae"):
        a, b = getattr(tr.comps, name).state_dict(), getattr(fresh, name).state_dict()
        assert all(torch.equal(a[k], b[k]) for k in b), name
    for name in ("unet", "text_encoder"):
        trained = {k.replace(".base_layer", ""): v for k, v in getattr(tr.comps, name).state_dict().items() if "lora_" not in k}
        base = getattr(fresh, name).state_dict()
        assert trained.keys() == base.keys()
        assert all(torch.equal(trained[k], base[k]) for k in base), name
    lora_b = [v for k, v in tr.trainable_state().items() if "lora_B" in k]
    assert lora_b and all(v.abs().sum() > 0 for v in lora_b)  # B starts at 0: training moved it
    assert all(p.dtype == torch.float32 for p in tr.trainable_state().values())


def test_saved_lora_loads_in_a_diffusers_pipeline_and_reproduces_outputs(backend, album_json, prior_dir, tmp_path):
    from diffusers import ControlNetModel, StableDiffusionControlNetPipeline

    tr = make(backend, album_json, prior_dir)
    tr.train()
    assert tr.save_weights(tmp_path) == ["pytorch_lora_weights.safetensors"]
    base, _ = resolve_source("tiny", "diffusion.base_model", backend)
    cn, _ = resolve_source("tiny", "diffusion.controlnet", backend)
    pipe = StableDiffusionControlNetPipeline.from_pretrained(
        base, controlnet=ControlNetModel.from_pretrained(cn), safety_checker=None, requires_safety_checker=False
    )
    pipe.load_lora_weights(str(tmp_path))
    batch = fixed_batch(tr)
    x = torch.randn(batch.latents.shape, generator=torch.Generator().manual_seed(0))
    for m in (tr.comps.unet, tr.comps.text_encoder):
        m.eval()
    with torch.no_grad():
        emb_a = tr.comps.text_encoder(batch.input_ids)[0]
        emb_b = pipe.text_encoder(batch.input_ids)[0]
        assert torch.equal(emb_a, emb_b)
        out_a = tr.predict(x, batch.timesteps, emb_a, batch.controls)
        tr.comps.unet, saved = pipe.unet, tr.comps.unet
        out_b = tr.predict(x, batch.timesteps, emb_b, batch.controls)
        pipe.unet.disable_lora()
        out_base = tr.predict(x, batch.timesteps, emb_b, batch.controls)
        tr.comps.unet = saved
    assert torch.equal(out_a, out_b)
    assert not torch.allclose(out_a, out_base)  # the file carries the trained adapter


def test_batch_composition(backend, album_json, prior_dir):
    tr = make(backend, album_json, prior_dir, batch_size=2)
    b = tr.sample_batch()
    assert b.n_instance == 2 and b.latents.shape[0] == 4 and len(b.prior_idx) == 2
    assert torch.equal(b.input_ids[:2], tr.album_ids[b.instance_idx])
    assert torch.equal(b.input_ids[2:], tr.prior_ids[b.prior_idx])
    assert torch.equal(b.controls[:2], tr.album.controls[b.instance_idx])
    assert torch.equal(b.controls[2:], tr.priors.controls[b.prior_idx])
    sf = tr.comps.vae.config.scaling_factor
    lat_mean = torch.cat([tr.album_latents["mean"][b.instance_idx], tr.prior_latents["mean"][b.prior_idx]]) * sf
    lat_std = torch.cat([tr.album_latents["std"][b.instance_idx], tr.prior_latents["std"][b.prior_idx]]) * sf
    assert ((b.latents - lat_mean).abs() <= 6 * lat_std + 1e-6).all()  # a draw from each row's own posterior
    assert set(tr.album.kinds) == {"photo", "head"}  # head crops are instance data
    no_head = make(backend, album_json, prior_dir, use_head_data=False)
    assert set(no_head.album.kinds) == {"photo"}


def test_loss_split_per_half(backend, album_json, prior_dir):
    tr = make(backend, album_json, prior_dir, batch_size=2, lambda_cppl=0.5)
    b = fixed_batch(tr)
    off = torch.tensor([0.3, 0.3, 2.0, 2.0]).view(4, 1, 1, 1)  # instance rows err by 0.3, prior rows by 2
    tr.predict = lambda noisy, t, emb, controls: b.noise + off
    terms = tr.losses(b)
    assert terms["rec"].item() == pytest.approx(0.09, rel=1e-5)
    assert terms["cppl"].item() == pytest.approx(4.0, rel=1e-5)
    assert terms["loss"].item() == pytest.approx(0.09 + 0.5 * 4.0, rel=1e-5)


def test_snr_weights_use_each_halfs_own_timesteps(backend):
    from diffusers.training_utils import compute_snr

    sched = load_components(backend, pose_conditioning=False).noise_scheduler
    per = torch.tensor([1.0, 2.0, 3.0, 4.0])
    t = torch.tensor([10, 900, 50, 500])
    rec, cppl = split_loss(per, t, 2, sched, gamma=5.0)
    w = lambda tt: torch.clamp(compute_snr(sched, tt), max=5.0) / compute_snr(sched, tt)  # noqa: E731
    assert rec.item() == pytest.approx((w(t[:2]) * per[:2]).mean().item())
    assert cppl.item() == pytest.approx((w(t[2:]) * per[2:]).mean().item())
    assert rec.item() != pytest.approx(per[:2].mean().item())  # the weighting did something


def test_masked_loss_ignores_background(backend, album_json, prior_dir):
    tr = make(backend, album_json, prior_dir, masked_loss=True, lambda_cppl=0.0)
    b = fixed_batch(tr)
    assert b.masks is not None and b.masks.min() < 0.5 < b.masks.max()
    err = (b.masks < 1e-6).float() * 5.0  # error only where no person
    tr.predict = lambda noisy, t, emb, controls: b.noise + err
    assert tr.losses(b)["rec"].item() == pytest.approx(0.0, abs=1e-9)
    tr.cfg = replace(tr.cfg, masked_loss=False)
    assert tr.losses(replace(b, masks=None))["rec"].item() > 0.1


def test_vanilla_mode_drops_pose_conditioning(backend, album_json, vanilla_prior_dir, prior_dir, monkeypatch):
    pose = make(backend, album_json, prior_dir)
    b = fixed_batch(pose)
    shuffled = replace(b, controls=torch.rand_like(b.controls))
    with torch.no_grad():
        assert pose.losses(b)["loss"] != pose.losses(shuffled)["loss"]  # pose-aware: the map matters

    from diffusers import ControlNetModel

    def boom(*a, **k):
        raise AssertionError("the ControlNet was called in vanilla mode")

    monkeypatch.setattr(ControlNetModel, "forward", boom)
    tr = make(backend, album_json, vanilla_prior_dir, pose_conditioning=False)
    assert tr.comps.controlnet is None
    b = fixed_batch(tr)
    assert b.controls is None
    with torch.no_grad():
        same = tr.losses(b)["loss"]
        tr.album.controls.uniform_()  # any skeleton map: nothing changes
        assert torch.equal(tr.losses(fixed_batch(tr))["loss"], same)
    tr.train()
    assert tr.step == CFG.max_steps


def test_resume_equivalence(backend, album_json, prior_dir, tmp_path):
    straight = make(backend, album_json, prior_dir, max_steps=6, checkpoint_every=3)
    straight.train(tmp_path / "a")
    first = make(backend, album_json, prior_dir, max_steps=6, checkpoint_every=3)
    first.train(tmp_path / "b", stop_after=4)  # "killed" after step 4; newest checkpoint: step 3
    assert [p.name for p in sorted((tmp_path / "b").glob("checkpoint-*"))] == ["checkpoint-0000003"]
    resumed = make(backend, album_json, prior_dir, max_steps=6, checkpoint_every=3)
    resumed.train(tmp_path / "b")
    assert resumed.step == straight.step == 6
    assert [r["loss"] for r in resumed.history] == [r["loss"] for r in straight.history]
    a, b = straight.trainable_state(), resumed.trainable_state()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    other = make(backend, album_json, prior_dir, max_steps=6, checkpoint_every=3, lora_rank=4)
    assert not other.load_latest(tmp_path / "b")  # another config never resumes these weights


def test_full_finetune_saves_diffusers_folders(backend, album_json, prior_dir, tmp_path):
    from pfavatar.diffusion.guidance import GuidanceModel

    tr = make(backend, album_json, prior_dir, finetune="full", max_steps=1, learning_rate=1e-4)
    tr.train()
    assert tr.save_weights(tmp_path) == ["unet", "text_encoder"]
    gm = GuidanceModel.load(backend, tmp_path)
    trained = tr.comps.unet.state_dict()
    assert all(torch.equal(v, trained[k]) for k, v in gm.comps.unet.state_dict().items())


def test_bf16_autocast_keeps_trainable_fp32_and_checkpointing_is_exact(backend, album_json, prior_dir):
    bf16 = make(replace(backend, mixed_precision="bf16"), album_json, prior_dir, max_steps=1)
    assert next(bf16.comps.controlnet.parameters()).dtype == torch.bfloat16  # frozen: stored in bf16
    bf16.train()
    assert all(p.dtype == torch.float32 for p in bf16.trainable_state().values())
    assert torch.isfinite(torch.tensor(bf16.history[-1]["loss"]))
    plain = make(backend, album_json, prior_dir, max_steps=1)
    ckpt = make(backend, album_json, prior_dir, max_steps=1, gradient_checkpointing=True)
    plain.train()
    ckpt.train()
    assert plain.history[-1]["loss"] == pytest.approx(ckpt.history[-1]["loss"], rel=1e-6)
    a, b = plain.trainable_state(), ckpt.trainable_state()
    assert all(torch.allclose(a[k], b[k], atol=1e-6) for k in a)


def test_checkpoints_are_pruned_and_pickle_free(backend, album_json, prior_dir, tmp_path):
    tr = make(backend, album_json, prior_dir, max_steps=7, checkpoint_every=1, checkpoints_keep=2)
    tr.train(tmp_path, stop_after=5)
    kept = sorted(tmp_path.glob("checkpoint-*"))
    assert [p.name for p in kept] == ["checkpoint-0000004", "checkpoint-0000005"]
    assert sorted(f.name for f in kept[-1].iterdir()) == ["optimizer.safetensors", "rng.safetensors", "state.json", "trainable.safetensors"]
