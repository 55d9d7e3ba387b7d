"""Benchmark: one ControlBooth training step with the real SD 1.5-size networks (random weights).

The UNet, OpenPose ControlNet, VAE and CLIP text encoder are the `random-sd15` backend's (SD 1.5's
configs, random weights, built once into --cache; nothing is downloaded): the compute is that
of the real model. One step is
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
import time

import torch


from pfavatar.diffusion.backends import DiffusionConfig, load_components
from pfavatar.diffusion.controlbooth import ControlBooth, ControlBoothConfig
from pfavatar.diffusion.guidance import GuidanceModel
from pfavatar.diffusion.priors import PriorsConfig
from pfavatar.testing.timing import fake_tuples, sync


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="auto")
    p.add_argument("--resolution", type=int, default=0, help="0: 512 on CUDA, 128 on CPU")
    p.add_argument("--steps", type=int, default=0, help="timed steps (0: 20 on CUDA, 2 on CPU)")
    p.add_argument("--gradient-checkpointing", action="store_true")
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--cache", default="results/cache/diffusion", help="where the random-sd15 backend is built once")
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    backend = DiffusionConfig(base_model="random-sd15", controlnet="random-sd15", device=args.device, builtin_cache=args.cache)
    cuda = torch.cuda.is_available() and args.device in ("auto", "cuda")
    res = args.resolution or (512 if cuda else 128)
    steps = args.steps or (20 if cuda else 2)
    default = ControlBoothConfig()
    cfg = ControlBoothConfig(resolution=res, max_steps=steps + 2, checkpoint_every=0,
                             gradient_checkpointing=args.gradient_checkpointing)
    t0 = time.time()
    comps = load_components(backend)
    print(f"loaded SD 1.5-size networks in {time.time() - t0:.1f} s "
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
