"""The BoothAvatar loop (paper eq. 5, plus the album term): L = w_sds L_3D-SDS + lambda_geo L_geo + w_photo L_album.

Each step: sample a camera around the canonical body (part zoom-ins included), render the
canonical NeRF at the scheduled resolution, upsample it for the UNet, and take an SDS step
conditioned on the body's skeleton map from that camera and a view-dependent prompt; add L_geo
on the hand and face part meshes; add the album's photometric + silhouette terms on fitted
photo rays. Checkpoints (resumable), periodic validation renders and a loss history per term.
Deterministic on CPU for a seed: every draw comes from the trainer's generators, which live on
the CPU, so a run on an accelerator draws the same numbers. Everything trained lives on the
trainer's device; a step reads nothing back from it except what the renderer must size: the
loss row stays on the device until the next log line (`log_every`) turns the rows into numbers.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Callable, Literal

import torch
from annotated_types import Ge
from tqdm import tqdm

from pfavatar.avatar.album_term import AlbumConfig, AlbumTerm
from pfavatar.avatar.geo import GeoConfig, GeoSampler, geo_loss
from pfavatar.avatar.schedules import Schedulable, ScheduleConfig, int_at, value_at
from pfavatar.avatar.sds import NoisePredictor, SDSConfig, sds_loss, timestep_range
from pfavatar.io.train_state import has_state, load_state, save_state
from pfavatar.body.camera import Camera
from pfavatar.body.sampler import CameraSampler, CameraSamplerConfig
from pfavatar.config import Count, NonNegative, NonNegativeInt, Positive, from_dict
from pfavatar.nerf.config import NerfConfig
from pfavatar.nerf.field import AvatarField
from pfavatar.nerf.field import make_optimizer, skip_if
from pfavatar.nerf.occupancy import OccupancyGrid
from pfavatar.nerf.render import background_color, render

log = logging.getLogger(__name__)

PART_PHRASES = {"body": "full body", "face": "close-up of the face", "left_hand": "close-up of the hand",
                "right_hand": "close-up of the hand", "left_foot": "close-up of the feet", "right_foot": "close-up of the feet"}


@dataclass(frozen=True)
class TrainConfig:
    """Optimization schedule of the canonical avatar."""

    steps: Count = 3000  # optimizer steps
    seed: NonNegativeInt = 0  # seed of every random draw (cameras, timesteps, noise, ray batches)
    lr: Schedulable[Positive] = 0.01  # Adam learning rate of hash grid and MLPs (schedulable)
    resolution: Schedulable[Annotated[float, Ge(8)]] = ScheduleConfig("step", ((0.0, 64.0), (0.25, 128.0), (0.5, 256.0), (0.75, 512.0)))  # NeRF render side in pixels (schedulable; multi-resolution)
    unet_resolution: Annotated[int, Ge(8)] = 512  # renders are upsampled to this side for the VAE/UNet
    upsample: Literal["image", "latents"] = "image"  # image: the render is upsampled before the VAE encodes it; latents: the VAE encodes the render at its own side (cheaper) and its latents are upsampled
    checkpoint_every: NonNegativeInt = 500  # steps between resumable checkpoints (0 = none; a finished run keeps none)
    validate_every: NonNegativeInt = 500  # steps between validation renders (0 = never)
    validation_size: Annotated[int, Ge(8)] = 128  # side of validation renders
    log_every: Count = 25  # steps between log lines


@dataclass(frozen=True)
class WeightsConfig:
    """Loss weights, each schedulable over training."""

    sds: Schedulable[NonNegative] = 1.0  # weight of the 3D-SDS term
    geo: Schedulable[NonNegative] = 1.0  # multiplies geo.weight (lambda_geo)
    album: Schedulable[NonNegative] = 1.0  # weight of the album photometric + silhouette term


@dataclass(frozen=True)
class PromptConfig:
    """View-dependent prompts for SDS."""

    template: str = "a photo of {token} {class_word}, {view} view, {part}"  # {token} {class_word} {view} {part}
    negative: str = ""  # the unconditional prompt of classifier-free guidance


@dataclass(frozen=True)
class BoothAvatarConfig:
    """Stage 2: distil the canonical avatar."""

    train: TrainConfig = field(default_factory=TrainConfig)
    sds: SDSConfig = field(default_factory=SDSConfig)
    geo: GeoConfig = field(default_factory=GeoConfig)
    album: AlbumConfig = field(default_factory=AlbumConfig)
    weights: WeightsConfig = field(default_factory=WeightsConfig)
    camera: CameraSamplerConfig = field(default_factory=CameraSamplerConfig)
    prompt: PromptConfig = field(default_factory=PromptConfig)
    personalized: bool = True  # load ControlBooth's weights (false: the base model, for comparison)


def load_guidance(cfg: BoothAvatarConfig, backend: dict, controlbooth: str | Path):
    """The SDS guidance of a run (ControlBooth's personalized model unless `personalized` is
    false), or None when the run's SDS weight is 0 (no diffusion model is loaded)."""
    if cfg.weights.sds == 0.0:
        return None
    from pfavatar.diffusion.backends import DiffusionConfig
    from pfavatar.diffusion.guidance import GuidanceModel

    return GuidanceModel.load(from_dict(DiffusionConfig, backend, prefix="diffusion"), controlbooth if cfg.personalized else None,
                              pose_conditioning=cfg.sds.skeleton)


def init_field(nerf_cfg: NerfConfig, body, device: torch.device | str = "cpu") -> AvatarField:
    """The body-only initialisation: the field's mesh prior from the canonical body, on `device`."""
    field = AvatarField(nerf_cfg.field).to(device)
    field.init_from_mesh(body.vertices.numpy(), body.faces.numpy())
    return field


class BoothAvatar:
    """Owns the field, its optimizer and the loss terms; `train` runs (or resumes) the loop."""

    def __init__(self, cfg: BoothAvatarConfig, nerf_cfg: NerfConfig, body, guidance=None, album: AlbumTerm | None = None,
                 class_word: str = "person", token: str = "sks",
                 start: tuple[AvatarField, OccupancyGrid] | None = None, device: torch.device | str | None = None):
        """`start`: a trained field and its occupancy grid to continue distilling from (default:
        the body-only initialisation). `device`: where the field and every loss term live (default:
        the guidance's device, else the CPU)."""
        self.cfg, self.nerf_cfg, self.body, self.guidance, self.album = cfg, nerf_cfg, body, guidance, album
        self.class_word, self.token = class_word, token
        self.device = torch.device(device if device is not None else guidance.device if guidance is not None else "cpu")
        torch.manual_seed(cfg.train.seed)
        if start is None:
            self.field = init_field(nerf_cfg, body, self.device)
            self.occupancy = OccupancyGrid(nerf_cfg.occupancy, field=self.field).to(self.device)
            self.occupancy.update(self.field, step=0)
        else:
            self.field, self.occupancy = (m.to(self.device) for m in start)
        if album is not None:
            album.device = self.device
            album.params.to(self.device)
        self.sds_field = self.field  # what SDS renders (a region edit renders the field only inside its region)
        self.optimizer = make_optimizer(self.field, 1.0, 1.0)  # rates set per step from the schedule
        if album is not None:
            for group in album.params.param_groups():  # the photos' colour transforms, camera and pose corrections
                self.optimizer.add_param_group(group)
        self.gen = torch.Generator().manual_seed(cfg.train.seed)
        self.sampler = CameraSampler(body, cfg.camera)
        self.geo = None
        if cfg.geo.enabled:
            parts = [tuple(t.numpy() for t in body.part_mesh(p)) for p in cfg.geo.parts]
            self.geo = GeoSampler(parts, (body.vertices.numpy(), body.faces.numpy()), cfg.geo, cfg.train.seed, self.device)
        self.history: list[dict] = []
        self._pending: list[dict] = []  # rows whose values are still on the device
        self.skipped = 0
        self.step = 0
        self._prompt_cache: dict[str, torch.Tensor] = {}

    # ---- SDS conditioning ----
    def _embed(self, prompt: str) -> torch.Tensor:
        if prompt not in self._prompt_cache:
            self._prompt_cache[prompt] = self.guidance.encode_prompts([prompt])
        return self._prompt_cache[prompt]

    def prompt_for(self, view: str, part: str) -> str:
        p = self.cfg.prompt
        return p.template.format(token=self.token, class_word=self.class_word, view=view, part=PART_PHRASES.get(part, part))

    def predictor(self, sample, size: int, bg: torch.Tensor) -> NoisePredictor:
        """The personalized UNet (+ ControlNet on the skeleton map unless vanilla SDS) for this camera."""
        from pfavatar.body.skeleton import skeleton_map

        g = self.guidance
        cond = self._embed(self.prompt_for(sample.view, sample.part))
        uncond = self._embed(self.cfg.prompt.negative)
        control = None
        if self.cfg.sds.skeleton:
            sk, _ = skeleton_map(self.body, sample.camera.resized(size, size))
            control = torch.from_numpy(sk).permute(2, 0, 1)[None].float() / 255.0

        def predict(x_t, t, scale):
            return g.predict_noise(x_t, t, cond, uncond, control=control, guidance_scale=scale)

        return predict

    def sds_term(self, step: int, total: int) -> tuple[torch.Tensor, dict]:
        cfg = self.cfg
        res = int_at(cfg.train.resolution, step, total)
        sample = self.sampler.sample(self.gen, progress=step / max(1, total))
        cam = sample.camera.resized(res, res)
        bg = background_color(self.nerf_cfg.render.train_background, self.gen)
        out = render(self.sds_field, self.occupancy, cam, bg_color=bg, cfg=self.nerf_cfg.render, generator=self.gen)
        img = out["rgb"].permute(2, 0, 1)[None]
        size = cfg.train.unet_resolution
        if res != size and cfg.train.upsample == "image":
            img = torch.nn.functional.interpolate(img, size=(size, size), mode="bilinear", align_corners=False)
        predictor = self.predictor(sample, size, bg)
        x = self.guidance.encode_images(img)
        side = size // self.guidance.latent_scale
        if x.shape[-1] != side:
            x = torch.nn.functional.interpolate(x, size=(side, side), mode="bilinear", align_corners=False)
        abar, T = self.guidance.alphas_cumprod, self.guidance.num_train_timesteps
        lo, hi = timestep_range(cfg.sds, step, total, T)
        t = torch.randint(lo, hi + 1, (1,), generator=self.gen)
        r = sds_loss(x, predictor, abar, t, value_at(cfg.sds.guidance_scale, step, total), cfg.sds.weighting,
                     cfg.sds.grad_clip, cfg.sds.grad_clip_value, generator=self.gen)
        return r.loss, {"sds": r.loss.detach(), "sds_grad": r.grad_norm, "sds_skipped": r.skipped, "t": int(t), "res": res,
                        "view": sample.view, "part": sample.part}

    # ---- the loop ----
    def losses(self, step: int, total: int) -> tuple[torch.Tensor, dict]:
        """This step's weighted total loss and its log row (one value per term)."""
        cfg = self.cfg
        loss = torch.zeros((), device=self.device)
        row: dict = {"step": step}
        w_sds = value_at(cfg.weights.sds, step, total)
        if w_sds > 0 and self.guidance is not None:
            l_sds, info = self.sds_term(step, total)
            loss = loss + w_sds * l_sds
            row.update(info)
        if self.geo is not None:
            w_geo = cfg.geo.weight * value_at(cfg.weights.geo, step, total)
            on, off = self.geo.batch(self.gen)
            l_geo = geo_loss(self.field.density(on), self.field.density(off), cfg.geo)
            loss = loss + w_geo * l_geo
            row["geo"] = l_geo.detach()
        w_album = value_at(cfg.weights.album, step, total)
        if self.album is not None and len(self.album) and w_album > 0:
            terms = self.album.loss(self.field, self.gen)
            loss = loss + w_album * (cfg.album.photo_weight * terms["photo"] + cfg.album.silhouette_weight * terms["silhouette"]
                                     + cfg.album.opacity_weight * terms["opacity"]
                                     + cfg.album.surface_weight * terms.get("surface", 0.0)
                                     + cfg.album.fill_weight * terms.get("fill", 0.0)
                                     + cfg.album.prior_weight * terms.get("prior", 0.0)
                                     + terms.get("appearance", 0.0) + terms.get("camera", 0.0) + terms.get("pose", 0.0))
            row.update({k: v.detach() for k, v in terms.items()})
        return loss, row

    def train_step(self, step: int, total: int) -> dict:
        """One optimizer step; the returned row's values may still be device tensors (`flush`)."""
        lr = value_at(self.cfg.train.lr, step, total)
        for group in self.optimizer.param_groups:
            group["lr"] = group.get("fixed_lr", lr)
        if step > 0 and step % self.nerf_cfg.occupancy.update_every == 0:
            self.occupancy.update(self.field, step=step, generator=self.gen)
        loss, row = self.losses(step, total)
        row["lr"] = lr
        self.optimizer.zero_grad(set_to_none=True)
        if loss.requires_grad:
            loss.backward()
            grads = [p.grad for p in self._trained() if p.grad is not None]
            nonfinite = ~torch.stack([torch.isfinite(g).all() for g in grads]).all()
            skip_if(self.optimizer, nonfinite)  # a non-finite gradient skips the step, decided on the device
            self.optimizer.step()
            row["_nonfinite"] = nonfinite
        row["loss"] = loss.detach()
        return row

    def flush(self) -> None:
        """Turn the pending rows' device values into numbers (one host sync) and append them to the
        history; count the skipped steps and SDS terms."""
        rows, self._pending = self._pending, []
        keys = [(i, k) for i, r in enumerate(rows) for k, v in r.items() if torch.is_tensor(v) and v.device.type != "cpu"]
        values = torch.stack([rows[i][k].float().reshape(()) for i, k in keys]).tolist() if keys else []
        for (i, k), v in zip(keys, values):
            rows[i][k] = v
        for r in rows:
            r = {k: float(v) if torch.is_tensor(v) else v for k, v in r.items()}
            self.skipped += int(r.pop("_nonfinite", 0) > 0) + int(r.pop("sds_skipped", 0) > 0)
            self.history.append(r)

    def _trained(self) -> list[torch.nn.Parameter]:
        return [p for group in self.optimizer.param_groups for p in group["params"]]

    def _modules(self) -> dict[str, torch.nn.Module]:
        """What a checkpoint holds besides the optimizer."""
        modules = {"field": self.field, "occupancy": self.occupancy}
        if self.album is not None:
            modules["photos"] = self.album.params
        return modules

    def _save(self, folder: Path, fingerprint: str) -> None:
        self.flush()
        save_state(folder, self.step, self._modules(), self.optimizer,
                   {"gen": self.gen}, {"history": self.history, "skipped": self.skipped, "fingerprint": fingerprint})

    def train(self, work: Path, validate: Callable[[int], None] | None = None, stop_after: int | None = None,
              fingerprint: str = "") -> list[dict]:
        """Run to `train.steps`, resuming from `work/state` when an interrupted run saved it with
        the same `fingerprint` (a hash of what the run depends on: a changed config, body or fit
        starts over). `stop_after` ends early (tests)."""
        cfg = self.cfg.train
        state = Path(work) / "state"
        if has_state(state) and not has_state(state, fingerprint):
            log.info("ignoring the saved state in %s: it was made with other settings or inputs", state)
        if has_state(state, fingerprint):
            self.step, extra = load_state(state, self._modules(), self.optimizer, {"gen": self.gen})
            self.history, self.skipped = extra["history"], extra["skipped"]
            log.info("resumed at step %d from %s", self.step, state)
        t0 = time.time()
        bar = tqdm(total=cfg.steps, initial=self.step, desc=type(self).__name__.lower(), mininterval=2.0)
        while self.step < cfg.steps:
            self._pending.append(self.train_step(self.step, cfg.steps))
            self.step += 1
            bar.update(1)
            if self.step % cfg.log_every == 0 or self.step == cfg.steps:
                self.flush()
                log.info("step %d/%d %s", self.step, cfg.steps,
                         " ".join(f"{k} {v:.4g}" for k, v in self.history[-1].items() if isinstance(v, float)))
            if validate is not None and cfg.validate_every and self.step % cfg.validate_every == 0:
                validate(self.step)
            if cfg.checkpoint_every and self.step % cfg.checkpoint_every == 0 and self.step < cfg.steps:
                self._save(state, fingerprint)  # never at the end: a finished run leaves nothing to resume
            if stop_after is not None and self.step >= stop_after:
                break
        self.flush()
        bar.close()
        log.info("trained %d steps in %.1f s (%d non-finite steps skipped)", self.step, time.time() - t0, self.skipped)
        return self.history


@torch.no_grad()
def render_cameras(field, occupancy, cameras: list[Camera], nerf_cfg: NerfConfig, bg=(1.0, 1.0, 1.0)) -> list[dict]:
    """Per camera, as numpy: straight (not premultiplied) RGB, premultiplied RGB (what the image
    metrics take with the alpha), alpha, depth (of the visible surface, along the ray) and the
    composite over `bg`."""
    views = []
    for cam in cameras:
        out = {k: v.cpu() for k, v in render(field, occupancy, cam, bg_color=torch.zeros(3), cfg=nerf_cfg.render).items()
               if torch.is_tensor(v) and v.ndim > 0}
        a = out["opacity"].clamp(0, 1)
        rgb = (out["rgb"] / a[..., None].clamp(min=1e-4)).clamp(0, 1)
        views.append({"rgb": rgb.numpy(), "premultiplied": out["rgb"].clamp(0, 1).numpy(), "alpha": a.numpy(),
                      "depth": (out["depth"] / a.clamp(min=1e-4)).numpy(),
                      "composite": (out["rgb"] + (1 - a[..., None]) * torch.tensor(bg)).clamp(0, 1).numpy()})
    return views
