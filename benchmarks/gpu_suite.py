"""GPU suite: the real-size cost of every diffusion stage (random-sd15 backend) against the targets.

One run (sized for at most 8 minutes on one H100, about 1.5 of them building the backend into the
cache the first time; not yet run on a GPU) measures,
through the product's own classes and the `random-sd15` backend loaded from its cache folder:
ControlBooth steps at 512 px (LoRA and full fine-tune, with and without gradient checkpointing),
prior sampling (the priors stage's own `generate_priors`), BoothAvatar as the workflow configures
it (the LoRA that the ControlBooth measurement saved, the album term on a synthetic album, L_geo,
occupancy updates, validation renders and checkpoints, on the trainer's own device) at each
resolution of the default schedule with the VAE encoder's share, and the NeRF renderer (pure
torch and tiny-cuda-nn when importable). It prints one table
with each stage's wall time extrapolated to the default config against the targets:
ControlBooth <= 90 s and <= 16 GB, priors (200 images) <= 60 s, BoothAvatar <= 15 min. A section
that fails becomes a row with its error (the other sections still run; exit status 1), so one
GPU session yields every figure it can.

    python benchmarks/gpu_suite.py                    # CUDA (or CPU, slowly) at real size
    python benchmarks/gpu_suite.py --smoke            # tiny backend, tiny sizes: any CPU, seconds
    python benchmarks/gpu_suite.py --cache DIR --json out.json
"""

from __future__ import annotations

import argparse
import gc
import json
import resource
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, replace
from pathlib import Path

import torch

from pfavatar.avatar.schedules import ScheduleConfig, int_at
from pfavatar.avatar.trainer import BoothAvatar, BoothAvatarConfig, TrainConfig, init_field
from pfavatar.diffusion.backends import DiffusionConfig, device_of, load_components
from pfavatar.diffusion.controlbooth import ControlBooth, ControlBoothConfig
from pfavatar.diffusion.guidance import GuidanceModel
from pfavatar.diffusion.priors import PriorsConfig, generate_priors
from pfavatar.nerf.config import FieldConfig, HashGridConfig, NerfConfig, OccupancyConfig, RenderConfig
from pfavatar.nerf.occupancy import OccupancyGrid
from pfavatar.synth.config import SynthConfig
from pfavatar.testing.timing import fake_tuples, sync
from pfavatar.nerf.render import render

TARGETS = {"controlbooth_s": 90.0, "controlbooth_gb": 16.0, "priors_s": 60.0, "boothavatar_s": 15 * 60.0}


@dataclass(frozen=True)
class Plan:
    """Sizes and counts of one suite run."""

    backend: str
    resolution: int  # ControlBooth and prior images (px)
    steps: int  # timed steps per measurement (after one warm-up)
    prior_batches: int  # timed prior batches (after one that includes loading)
    prior_steps: int  # sampler steps per prior image
    sds: TrainConfig  # BoothAvatar schedule measured (resolution points, UNet side)
    nerf: NerfConfig
    album: SynthConfig  # the synthetic album of the album term


REAL = Plan("random-sd15", 512, 3, 1, PriorsConfig().steps, TrainConfig(), NerfConfig(), SynthConfig(n_photos=4))
SMOKE = Plan(
    "tiny", 32, 1, 2, 2,
    TrainConfig(steps=8, resolution=ScheduleConfig("step", ((0.0, 16.0), (0.5, 32.0))), unet_resolution=32),
    NerfConfig(field=FieldConfig(hash_grid=HashGridConfig(n_levels=4, log2_table_size=12, max_resolution=64), hidden_dim=16),
               occupancy=OccupancyConfig(resolution=16, warmup_steps=0, update_every=2), render=RenderConfig(step_size=0.05, max_steps=64)),
    SynthConfig(n_photos=2, width=64, height=96, gt_size=64, texture_size=128, supersample=1, occluder_probability=0.0),
)


def measure(fn, n: int, device: torch.device) -> tuple[float, float | None]:
    """(seconds per call over n calls after one warm-up, peak GPU GiB over all of them or None)."""
    if device.type == "cuda":
        torch.cuda.empty_cache()
        torch.cuda.reset_peak_memory_stats()
    fn()
    sync(device)
    t = time.perf_counter()
    for _ in range(n):
        fn()
    sync(device)
    s = (time.perf_counter() - t) / n
    return s, torch.cuda.max_memory_allocated() / 2**30 if device.type == "cuda" else None


def release(device: torch.device) -> None:
    gc.collect()
    if device.type == "cuda":
        torch.cuda.empty_cache()


def controlbooth_rows(plan: Plan, backend: DiffusionConfig, work: Path) -> list[dict]:
    """ControlBooth steps in each fine-tuning setting; the default setting's weights are saved to
    work/controlbooth for the BoothAvatar measurement (the personalized guidance it loads)."""
    default = ControlBoothConfig()
    rows = []
    for finetune in ("lora", "full"):
        for checkpointing in (False, True):
            cfg = ControlBoothConfig(resolution=plan.resolution, finetune=finetune, gradient_checkpointing=checkpointing,
                                     checkpoint_every=0, learning_rate=default.learning_rate if finetune == "lora" else 2e-6)
            tr = ControlBooth(cfg, backend, fake_tuples(1, plan.resolution, "photo"), fake_tuples(1, plan.resolution, "prior"))
            s, peak = measure(tr.train_step, plan.steps, tr.device)
            is_default = finetune == default.finetune and checkpointing == default.gradient_checkpointing
            if is_default:
                tr.save_weights(work / "controlbooth")
            rows.append(dict(
                stage="controlbooth", setting=f"{finetune}, checkpointing {'on' if checkpointing else 'off'}, {plan.resolution} px",
                rate=f"{s:.3f} s/step", peak_gb=peak, wall_s=default.max_steps * s,
                target=f"<= {TARGETS['controlbooth_s']:.0f} s, <= {TARGETS['controlbooth_gb']:.0f} GB" if is_default else "",
                ok=(default.max_steps * s <= TARGETS["controlbooth_s"] and (peak or 0) <= TARGETS["controlbooth_gb"])
                if is_default else None,
            ))
            del tr
            release(device_of(backend))
    return rows


def priors_row(plan: Plan, backend: DiffusionConfig, body, work: Path) -> dict:
    """generate_priors (the priors stage) on 1 and on 1 + prior_batches batches, after a warm-up
    run: the difference is sampling alone, the rest loading."""
    from pfavatar.body.prior_poses import write_prior_poses

    default = PriorsConfig()
    poses = work / "poses"
    write_prior_poses(poses, body, default.batch_size, plan.resolution, seed=0)
    times = []
    for run, batches in enumerate((1, 1, 1 + plan.prior_batches)):
        cfg = replace(default, num_images=batches * default.batch_size, resolution=plan.resolution, steps=plan.prior_steps,
                      poses=str(poses))
        sync(device_of(backend))
        t = time.perf_counter()
        generate_priors(cfg, backend, "woman", True, work / f"priors_{run}")
        sync(device_of(backend))
        times.append(time.perf_counter() - t)
        release(device_of(backend))
    batch_s = (times[2] - times[1]) / plan.prior_batches
    ips = default.batch_size / batch_s
    load_s = max(0.0, times[1] - batch_s)
    wall = load_s + default.num_images / ips * default.steps / plan.prior_steps
    return dict(stage="priors", setting=f"batch {default.batch_size}, {plan.prior_steps} steps, {plan.resolution} px",
                rate=f"{ips:.2f} images/s", peak_gb=None, wall_s=wall, target=f"<= {TARGETS['priors_s']:.0f} s",
                ok=wall <= TARGETS["priors_s"], load_s=load_s)


def synthetic_album(plan: Plan, work: Path):
    """(results root with samples.json, the album's true fit) of a small synthetic album: a
    BoothAvatar step costs the same for any album size."""
    from pfavatar.body.anny_model import AnnyModel
    from pfavatar.body.album_fit import AlbumFit
    from pfavatar.synth.generator import album_samples, generate, ground_truth_fit

    root = work / "results"
    out = root / "data" / "bench"
    out.mkdir(parents=True)
    generate(plan.album, "bench", out)
    samples = album_samples(out, root, "woman")
    (root / "samples.json").write_text(json.dumps(samples))
    return root, AlbumFit.from_json(ground_truth_fit(out, [x["id"] for x in samples["samples"]]), AnnyModel())


def boothavatar_rows(plan: Plan, backend: DiffusionConfig, work: Path) -> list[dict]:
    """BoothAvatar as the workflow runs it: the ControlBooth LoRA (when its measurement saved one),
    the album term, L_geo and the occupancy updates, at each resolution of the schedule over one
    occupancy-update period (one warm-up step first; the rows stay on the device until the
    window's end, like a log line); validation renders and checkpoints timed once each and added
    at the default config's rate. Also the VAE encoder's and the render's shares of a step."""
    from pfavatar.avatar.album_term import AlbumTerm
    from pfavatar.avatar.trainer import render_cameras
    from pfavatar.entry.boothavatar import validation_cameras

    lora = work / "controlbooth"
    gm = GuidanceModel.load(backend, lora if lora.is_dir() else None)
    default = BoothAvatarConfig()
    cfg = replace(default, train=plan.sds)
    root, fit = synthetic_album(plan, work)
    album = AlbumTerm.build(root / "samples.json", root, fit, cfg.album)
    tr = BoothAvatar(cfg, plan.nerf, fit.body, guidance=gm, album=album, class_word="woman")
    total, window = default.train.steps, plan.nerf.occupancy.update_every
    counts: dict[int, int] = {}  # steps at each render resolution: the plan's schedule over the default step count
    for step in range(total):
        r = int_at(plan.sds.resolution, step, total)
        counts[r] = counts.get(r, 0) + 1
    size = plan.sds.unet_resolution

    def vae_pass():
        img = torch.rand(1, 3, size, size, device=gm.device, requires_grad=True)
        gm.encode_images(img).sum().backward()

    def steps(first: int) -> None:
        for s in range(first, first + window):  # includes one occupancy update
            tr._pending.append(tr.train_step(s, total))
        tr.flush()

    vae_s, _ = measure(vae_pass, plan.steps, gm.device)
    rows, wall = [], 0.0
    for res, n in sorted(counts.items()):
        first = next(s for s in range(total) if int_at(plan.sds.resolution, s, total) == res)
        first = (first // window + 1) * window - 1  # a window that starts just before an update
        window_s, peak = measure(lambda: steps(first), 1, gm.device)
        s = window_s / window
        render_s, _ = measure(lambda: render_pass(tr.field, tr.occupancy, res, plan.nerf), plan.steps, tr.device)
        wall += n * s
        rows.append(dict(stage="boothavatar", setting=f"render {res} px -> UNet {size} px, {n} steps",
                         rate=f"{s:.3f} s/step (VAE enc fwd+bwd {vae_s / s:.0%}, render on {tr.device.type} {render_s / s:.0%})",
                         peak_gb=peak, wall_s=n * s, target="", ok=None, vae_s=vae_s, render_s=render_s, step_s=s))
    cams = validation_cameras(fit.body, default.train.validation_size)
    val_s, _ = measure(lambda: render_cameras(tr.field, tr.occupancy, cams, plan.nerf), 1, tr.device)
    ckpt_s, _ = measure(lambda: tr._save(work / "state", "bench"), 1, tr.device)
    periodic = val_s * (total // default.train.validate_every) + ckpt_s * (total // default.train.checkpoint_every)
    rows.append(dict(stage="boothavatar", setting="validation renders and checkpoints", rate=f"{val_s:.2f} s + {ckpt_s:.2f} s each",
                     peak_gb=None, wall_s=periodic, target="", ok=None))
    wall += periodic
    rows.append(dict(stage="boothavatar", setting=f"whole schedule, {total} steps", rate="", peak_gb=None,
                     wall_s=wall, target=f"<= {TARGETS['boothavatar_s'] / 60:.0f} min", ok=wall <= TARGETS["boothavatar_s"]))
    del tr, gm
    release(device_of(backend))
    return rows


def render_pass(field, occupancy, res: int, cfg: NerfConfig) -> None:
    """One differentiable render (forward + backward) of a res x res view of the body."""
    from pfavatar.body.camera import Camera

    cam = Camera.orbit(20.0, 5.0, 3.0, 40.0, res, res, target=(0.0, 0.85, 0.0))
    render(field, occupancy, cam, bg_color=torch.ones(3, device=field.bbox_min.device), cfg=cfg.render)["rgb"].mean().backward()


def nerf_rows(plan: Plan, body, device: torch.device) -> list[dict]:
    """Rays/s of a differentiable render of the body-initialised field on the suite's device."""
    from pfavatar.nerf import hashgrid

    backends = ["torch"] + (["tcnn"] if device.type == "cuda" and hashgrid._tcnn is not None else [])
    res = plan.resolution
    rows = []
    for name in backends:
        cfg = replace(plan.nerf, field=replace(plan.nerf.field, hash_grid=replace(plan.nerf.field.hash_grid, backend=name)))
        field = init_field(cfg, body).to(device)
        occ = OccupancyGrid(cfg.occupancy, field=field).to(device)
        occ.update(field)
        s, peak = measure(lambda: render_pass(field, occ, res, cfg), plan.steps, device)
        rows.append(dict(stage="nerf render", setting=f"{name} on {device.type}, {res} x {res} px, forward + backward",
                         rate=f"{res * res / s:,.0f} rays/s", peak_gb=peak, wall_s=None, target="", ok=None))
    return rows


def table(rows: list[dict]) -> str:
    head = ["stage", "setting", "measured", "peak GB", "default config", "target", "ok"]
    cells = [[r["stage"], r["setting"], r["rate"], f"{r['peak_gb']:.2f}" if r["peak_gb"] is not None else "-",
              f"{r['wall_s']:.0f} s" if r["wall_s"] is not None else "-", r["target"] or "-",
              {True: "yes", False: "NO", None: "-"}[r["ok"]]] for r in rows]
    widths = [max(len(c[i]) for c in [head, *cells]) for i in range(len(head))]
    line = lambda c: "| " + " | ".join(x.ljust(w) for x, w in zip(c, widths)) + " |"  # noqa: E731
    return "\n".join([line(head), "|" + "|".join("-" * (w + 2) for w in widths) + "|", *map(line, cells)])


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--smoke", action="store_true", help="tiny backend and sizes (CPU, seconds): checks the suite runs")
    p.add_argument("--device", default="auto")
    p.add_argument("--cache", default="results/cache/diffusion", help="where the built-in backend is built once")
    p.add_argument("--json", default="", help="also write the rows here")
    args = p.parse_args(argv)
    plan = SMOKE if args.smoke else REAL
    backend = DiffusionConfig(base_model=plan.backend, controlnet=plan.backend, device=args.device, builtin_cache=args.cache)
    device = device_of(backend)
    from pfavatar.body.config import build_body

    t0 = time.perf_counter()
    load_components(backend)  # builds the backend into the cache once (minutes at real size)
    release(device)
    body = build_body()
    print(f"device {torch.cuda.get_device_name(device) if device.type == 'cuda' else f'cpu ({torch.get_num_threads()} threads)'}, "
          f"backend {plan.backend}, setup {time.perf_counter() - t0:.0f} s", flush=True)
    with tempfile.TemporaryDirectory() as work:
        sections = [
            ("controlbooth", lambda: controlbooth_rows(plan, backend, Path(work))),
            ("priors", lambda: [priors_row(plan, backend, body, Path(work))]),
            ("boothavatar", lambda: boothavatar_rows(plan, backend, Path(work))),
            ("nerf render", lambda: nerf_rows(plan, body, device)),
        ]
        rows = []
        for name, run in sections:
            try:
                rows += run()
            except Exception as exc:  # noqa: BLE001 - one failing section must not cost the others' figures
                traceback.print_exc()
                rows.append(dict(stage=name, setting=f"FAILED: {type(exc).__name__}: {str(exc)[:120]}", rate="",
                                 peak_gb=None, wall_s=None, target="", ok=False, error=True))
                release(device)
    print(table(rows))
    print(f"total {time.perf_counter() - t0:.0f} s; process peak RSS "
          f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20:.1f} GiB")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return rows


if __name__ == "__main__":
    sys.exit(1 if any(r.get("error") for r in main()) else 0)
