"""The guidance wrapper SDS uses: CFG noise prediction, pose conditioning, personalization loading."""

import torch

from pfavatar.diffusion.guidance import GuidanceModel

from cb_support import RES, make, write_album, write_pose_folder


def test_predict_noise_cfg_and_pose(backend):
    gm = GuidanceModel.load(backend)
    cond = gm.encode_prompts(["a photo of sks woman, front view"])
    uncond = gm.encode_prompts([""])
    g = torch.Generator().manual_seed(0)
    z = torch.randn(1, 4, RES // gm.latent_scale, RES // gm.latent_scale, generator=g)
    ctrl = torch.rand(1, 3, RES, RES, generator=g)
    t = torch.tensor([500])
    e_c = gm.predict_noise(z, t, cond, control=ctrl)
    e_u = gm.predict_noise(z, t, uncond, control=ctrl)
    e = gm.predict_noise(z, t, cond, uncond, control=ctrl, guidance_scale=7.5)
    # The guided pass runs both prompts as one batch, the references one by one: their roundings
    # differ, and the combination multiplies that by up to 1 + 2 * 7.5. Tolerate it relative to
    # the predictions' magnitude (not the difference's, which can be near 0).
    scale = (1 + 2 * 7.5) * torch.maximum(e_c.abs().max(), e_u.abs().max())
    assert (e - (e_u + 7.5 * (e_c - e_u))).abs().max() <= 1e-5 * scale
    assert not torch.allclose(e_c, gm.predict_noise(z, t, cond, control=torch.zeros_like(ctrl)))  # the pose matters
    images = torch.rand(1, 3, RES, RES, generator=g, requires_grad=True)
    gm.encode_images(images).sum().backward()  # SDS backpropagates through the VAE encoder
    assert images.grad is not None and images.grad.abs().sum() > 0


def test_guidance_loads_controlbooth_output(backend, tmp_path):
    album = write_album(tmp_path / "results")
    from pfavatar.diffusion.priors import PriorsConfig, generate_priors

    priors = tmp_path / "p"
    cfg = PriorsConfig(num_images=2, resolution=RES, steps=1, batch_size=2, poses=str(write_pose_folder(tmp_path / "poses", 2)))
    generate_priors(cfg, backend, "woman", True, priors)
    tr = make(backend, album, priors, max_steps=2)
    tr.train()
    tr.save_weights(tmp_path / "cb")
    gm = GuidanceModel.load(backend, tmp_path / "cb")
    base = GuidanceModel.load(backend)
    ids = tr._tokenize(["a photo of sks woman"])
    tr.comps.text_encoder.eval()
    with torch.no_grad():
        assert torch.equal(gm.encode_prompts(["a photo of sks woman"]), tr.comps.text_encoder(ids)[0])
    assert not torch.equal(gm.encode_prompts(["a photo of sks woman"]), base.encode_prompts(["a photo of sks woman"]))
