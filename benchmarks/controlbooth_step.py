"""Benchmark: one ControlBooth training step with the real SD 1.5-size networks (random weights).

The UNet, OpenPose ControlNet, VAE and CLIP text encoder are built from SD 1.5's configs
(written below; nothing is downloaded): the compute is that of the real model. One step is
1 album + 1 prior sample, LoRA rank 16 on UNet and text encoder, cached VAE latents (the VAE
only encodes the fixed images once). bf16 autocast on CUDA; fp32 on CPU at a small resolution.
Also times one classifier-free-guided UNet + ControlNet forward (prior generation, sample
grid and SDS cost) and projects the wall time of the default recipe.

    python benchmarks/controlbooth_step.py                 # CUDA at 512 if available, else CPU at 128
    python benchmarks/controlbooth_step.py --resolution 256 --steps 2 --device cpu
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import torch


from pfavatar.diffusion.backends import Components, DiffusionConfig
from pfavatar.diffusion.controlbooth import ControlBooth, ControlBoothConfig
from pfavatar.diffusion.data import TupleSet
from pfavatar.diffusion.guidance import GuidanceModel
from pfavatar.diffusion.priors import PriorsConfig
from pfavatar.diffusion.tiny import write_vocab

SD15_BLOCKS = dict(
    down_block_types=("CrossAttnDownBlock2D", "CrossAttnDownBlock2D", "CrossAttnDownBlock2D", "DownBlock2D"),
    block_out_channels=(320, 640, 1280, 1280),
    layers_per_block=2,
    attention_head_dim=8,
    cross_attention_dim=768,
    norm_num_groups=32,
    norm_eps=1e-5,
    act_fn="silu",
    downsample_padding=1,
    flip_sin_to_cos=True,
    freq_shift=0,
)
SD15_UNET = dict(
    sample_size=64, in_channels=4, out_channels=4, center_input_sample=False, mid_block_scale_factor=1,
    up_block_types=("UpBlock2D", "CrossAttnUpBlock2D", "CrossAttnUpBlock2D", "CrossAttnUpBlock2D"), **SD15_BLOCKS,
)
SD15_CONTROLNET = dict(
    in_channels=4, conditioning_embedding_out_channels=(16, 32, 96, 256), controlnet_conditioning_channel_order="rgb",
    **SD15_BLOCKS,
)
SD15_VAE = dict(
    in_channels=3, out_channels=3, latent_channels=4, layers_per_block=2, sample_size=512, norm_num_groups=32,
    block_out_channels=(128, 256, 512, 512), act_fn="silu",
    down_block_types=("DownEncoderBlock2D",) * 4, up_block_types=("UpDecoderBlock2D",) * 4,
)
SD15_TEXT = dict(
    vocab_size=49408, hidden_size=768, intermediate_size=3072, num_hidden_layers=12, num_attention_heads=12,
    max_position_embeddings=77, hidden_act="quick_gelu", projection_dim=768, bos_token_id=0, eos_token_id=2, pad_token_id=1,
)
SD15_SCHEDULER = dict(beta_start=0.00085, beta_end=0.012, beta_schedule="scaled_linear", num_train_timesteps=1000)


def build_sd15() -> Components:
    from diffusers import AutoencoderKL, ControlNetModel, DDPMScheduler, UNet2DConditionModel
    from transformers import CLIPTextConfig, CLIPTextModel, CLIPTokenizer

    with tempfile.TemporaryDirectory() as d:
        write_vocab(Path(d))
        tokenizer = CLIPTokenizer.from_pretrained(d, model_max_length=77)
    torch.manual_seed(0)
    comps = Components(
        unet=UNet2DConditionModel(**SD15_UNET), vae=AutoencoderKL(**SD15_VAE),
        text_encoder=CLIPTextModel(CLIPTextConfig(**SD15_TEXT)), tokenizer=tokenizer,
        noise_scheduler=DDPMScheduler(**SD15_SCHEDULER), controlnet=ControlNetModel(**SD15_CONTROLNET),
        sources={"benchmark": "sd15-random"},
    )
    for m in (comps.unet, comps.vae, comps.text_encoder, comps.controlnet):
        m.requires_grad_(False).eval()
    return comps


def fake_tuples(n: int, res: int, kind: str) -> TupleSet:
    g = torch.Generator().manual_seed(1)
    return TupleSet(
        ids=[f"{kind}{i}" for i in range(n)], kinds=[kind] * n, captions=["a photo of sks woman, front view, full body"] * n,
        images=torch.rand(n, 3, res, res, generator=g) * 2 - 1, controls=torch.rand(n, 3, res, res, generator=g),
        masks=torch.ones(n, 1, res, res),
    )


def sync(device):
    if device.type == "cuda":
        torch.cuda.synchronize()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="auto")
    p.add_argument("--resolution", type=int, default=0, help="0: 512 on CUDA, 128 on CPU")
    p.add_argument("--steps", type=int, default=0, help="timed steps (0: 20 on CUDA, 2 on CPU)")
    p.add_argument("--gradient-checkpointing", action="store_true")
    p.add_argument("--threads", type=int, default=0)
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    backend = DiffusionConfig(base_model="benchmark", controlnet="benchmark", device=args.device)
    cuda = torch.cuda.is_available() and args.device in ("auto", "cuda")
    res = args.resolution or (512 if cuda else 128)
    steps = args.steps or (20 if cuda else 2)
    default = ControlBoothConfig()
    cfg = ControlBoothConfig(resolution=res, max_steps=steps + 2, checkpoint_every=0,
                             gradient_checkpointing=args.gradient_checkpointing)
    t0 = time.time()
    comps = build_sd15()
    print(f"built SD 1.5-size networks in {time.time() - t0:.1f} s "
          f"(UNet {sum(p.numel() for p in comps.unet.parameters()) / 1e6:.0f} M, "
          f"ControlNet {sum(p.numel() for p in comps.controlnet.parameters()) / 1e6:.0f} M, "
          f"text {sum(p.numel() for p in comps.text_encoder.parameters()) / 1e6:.0f} M params)")
    tr = ControlBooth(cfg, backend, fake_tuples(1, res, "photo"), fake_tuples(1, res, "prior"), comps=comps)
    dev = tr.device
    n_train = sum(p.numel() for p in tr.trainable_state().values())
    print(f"device {dev} ({torch.cuda.get_device_name() if dev.type == 'cuda' else f'{torch.get_num_threads()} CPU threads'}), "
          f"autocast {tr.dtype}, resolution {res}, trainable LoRA params {n_train / 1e6:.2f} M")
    for _ in range(2):  # warm-up (allocator, kernels)
        tr.train_step()
    sync(dev)
    if dev.type == "cuda":
        torch.cuda.reset_peak_memory_stats()
    t = time.time()
    for _ in range(steps):
        tr.train_step()
    sync(dev)
    step_s = (time.time() - t) / steps
    peak = (torch.cuda.max_memory_allocated() / 2**30 if dev.type == "cuda"
            else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20)
    print(f"train step (1 album + 1 prior): {step_s:.3f} s/step = {1 / step_s:.2f} steps/s; "
          f"peak {'GPU allocated' if dev.type == 'cuda' else 'process RSS'} {peak:.2f} GiB")

    gm = GuidanceModel(tr.comps, dev, tr.dtype)  # the same modules, frozen: CFG forward cost
    lat = res // 8
    z = torch.randn(1, 4, lat, lat, device=dev)
    cond = gm.encode_prompts(["a photo of a woman"])
    ctrl = torch.rand(1, 3, res, res, device=dev)
    gm.predict_noise(z, torch.tensor([500]), cond, cond, control=ctrl)
    sync(dev)
    n_fwd = 3 if dev.type == "cuda" else 1
    t = time.time()
    for _ in range(n_fwd):
        gm.predict_noise(z, torch.tensor([500]), cond, cond, control=ctrl)
    sync(dev)
    fwd_s = (time.time() - t) / n_fwd
    print(f"CFG UNet+ControlNet forward (batch 2): {fwd_s:.3f} s")

    pri = PriorsConfig()
    train_s = default.max_steps * step_s
    priors_s = pri.num_images * pri.steps * fwd_s
    grid_s = 2 * len(default.sample_views) * default.sample_steps * fwd_s
    print(f"projected default recipe at {res} px on this device: training {default.max_steps} steps {train_s:.0f} s; "
          f"priors ({pri.num_images} images x {pri.steps} steps, once per class) {priors_s:.0f} s; "
          f"sample grid {grid_s:.0f} s (unbatched upper bound)")


if __name__ == "__main__":
    main()
