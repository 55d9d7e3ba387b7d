"""Seconds per 3D-SDS iteration with the real SD 1.5-size networks (random weights from configs).

One iteration = render the canonical NeRF at the schedule's resolution (when pfavatar.nerf is
importable), upsample to the UNet resolution, VAE-encode (differentiable), ControlNet + UNet on
a classifier-free-guidance batch of 2, the SDS backward through the VAE encoder (and the
renderer). The compute is that of the real models; only the weights are random.

    python benchmarks/boothavatar_sds.py                 # CUDA if available, else CPU at 64 px
    python benchmarks/boothavatar_sds.py --unet-res 512 --render-res 64 128 256 512 --iters 5
"""

from __future__ import annotations

import argparse
import json
import time

import torch
from diffusers import AutoencoderKL, ControlNetModel, UNet2DConditionModel

from pfavatar.avatar.sds import sds_loss

SD15_UNET = dict(
    sample_size=64, in_channels=4, out_channels=4, layers_per_block=2,
    block_out_channels=(320, 640, 1280, 1280), cross_attention_dim=768, attention_head_dim=8,
    down_block_types=("CrossAttnDownBlock2D", "CrossAttnDownBlock2D", "CrossAttnDownBlock2D", "DownBlock2D"),
    up_block_types=("UpBlock2D", "CrossAttnUpBlock2D", "CrossAttnUpBlock2D", "CrossAttnUpBlock2D"),
)
SD15_VAE = dict(
    in_channels=3, out_channels=3, latent_channels=4, block_out_channels=(128, 256, 512, 512), layers_per_block=2,
    down_block_types=("DownEncoderBlock2D",) * 4, up_block_types=("UpDecoderBlock2D",) * 4, sample_size=512,
)


def build(device, dtype):
    unet = UNet2DConditionModel(**SD15_UNET)
    control = ControlNetModel.from_unet(unet)
    vae = AutoencoderKL(**SD15_VAE)
    for m in (unet, control, vae):
        m.requires_grad_(False).to(device).eval()
        if dtype != torch.float32:
            m.to(dtype)
    return unet, control, vae


def renderer(device):
    """Render the body-initialised canonical NeRF (default `nerf` config) from a front camera:
    (1, 3, r, r), differentiable w.r.t. the field."""
    from pfavatar.avatar.trainer import init_field
    from pfavatar.body.camera import Camera
    from pfavatar.body.config import build_body
    from pfavatar.nerf.config import NerfConfig
    from pfavatar.nerf.occupancy import OccupancyGrid
    from pfavatar.nerf.render import render

    cfg = NerfConfig()
    body = build_body()
    field = init_field(cfg, body).to(device)
    occ = OccupancyGrid(cfg.occupancy, field=field).to(device)
    occ.update(field)

    def draw(r: int) -> torch.Tensor:
        cam = Camera.orbit(20.0, 5.0, 3.0, 40.0, r, r, target=(0.0, 0.85, 0.0))
        out = render(field, occ, cam, bg_color=torch.rand(3, device=device), cfg=cfg.render)
        return out["rgb"].permute(2, 0, 1)[None]

    return draw


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--render-res", type=int, nargs="+", default=None)
    ap.add_argument("--unet-res", type=int, default=None)
    ap.add_argument("--iters", type=int, default=None)
    ap.add_argument("--no-nerf", action="store_true", help="skip the NeRF render (diffusion part only)")
    ap.add_argument("--dtype", default="bf16", choices=["bf16", "fp16", "fp32"])
    args = ap.parse_args()
    cuda = torch.cuda.is_available()
    device = torch.device("cuda" if cuda else "cpu")
    dtype = {"bf16": torch.bfloat16, "fp16": torch.float16, "fp32": torch.float32}[args.dtype] if cuda else torch.float32
    unet_res = args.unet_res or (512 if cuda else 64)
    render_res = args.render_res or ([64, 128, 256, 512] if cuda else [64])
    iters = args.iters or (5 if cuda else 2)
    torch.manual_seed(0)
    unet, control, vae = build(device, dtype)
    abar = torch.linspace(0.9991, 0.0047, 1000, device=device)
    text = torch.randn(2, 77, 768, device=device, dtype=dtype)
    render = None if args.no_nerf else renderer(device)
    results = []
    for r in render_res:
        image_param = torch.rand(1, 3, r, r, device=device, requires_grad=True)
        skeleton = torch.rand(2, 3, unet_res, unet_res, device=device, dtype=dtype)

        def predictor(x_t, t, scale):
            xin = torch.cat([x_t, x_t]).to(dtype)
            tt = torch.cat([t, t])
            down, mid = control(xin, tt, encoder_hidden_states=text, controlnet_cond=skeleton, return_dict=False)
            eps = unet(xin, tt, encoder_hidden_states=text, down_block_additional_residuals=down,
                       mid_block_additional_residual=mid).sample
            eps_u, eps_c = eps.float().chunk(2)
            return eps_u + scale * (eps_c - eps_u)

        times = []
        for i in range(iters + 1):
            if cuda:
                torch.cuda.synchronize()
            t0 = time.perf_counter()
            rgb = render(r) if render is not None else image_param
            x = torch.nn.functional.interpolate(rgb, size=(unet_res, unet_res), mode="bilinear", align_corners=False)
            with torch.autocast(device.type, dtype=dtype, enabled=cuda):
                lat = vae.encode(x.to(dtype) * 2 - 1).latent_dist.sample() * 0.18215
            res = sds_loss(lat.float(), predictor, abar, torch.tensor([500], device=device), 7.5)
            res.loss.backward()
            if cuda:
                torch.cuda.synchronize()
            if i > 0:  # first iteration is warm-up
                times.append(time.perf_counter() - t0)
        row = {"device": torch.cuda.get_device_name() if cuda else "cpu", "dtype": str(dtype), "render_res": r,
               "unet_res": unet_res, "nerf_render": render is not None,
               "s_per_iter": sum(times) / len(times), "iters": len(times)}
        if cuda:
            row["peak_mem_gb"] = torch.cuda.max_memory_allocated() / 2**30
        results.append(row)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
