"""The album photometric term: fitted photos as posed-space supervision of the canonical field.

`AlbumTerm.build` reads stage-1 artifacts (prep/<subject>/samples.json: photos and person
masks) and the album body fit (bodyfit/<subject>/fit.json, `pfavatar.body.fit`), keeps the
photos the fit marked usable, and prepares each one's pixel maps (`PhotoSource`). Each step,
`loss` draws rays from a few photos, renders them through the canonical field and returns a
photometric term on person pixels, a silhouette term (person vs background near the body),
an opacity term that pushes every ray to be either empty or opaque (a crisp surface, not a
haze), a surface-colour term: the field's colour at the exact canonical surface point
each person pixel shows, which converges in a fraction of the steps ray rendering needs, and
optionally a fill term on the surface no trained photo saw (`pfavatar.avatar.surface_fill`).

Each photo's learned colour transform, key light, camera and pose corrections (`PhotoParams`) sit
between the field and that photo's pixels in both colour terms; the light shades by the fitted
body's normal each pixel shows (`PhotoSource.normal`). `holdout` photos, those whose surface the
other photos see best, are kept out of every term: the avatar's prediction of them is its quality
figure without ground truth (scored by the render stage, `pfavatar.evaluate.holdout`).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import torch
from annotated_types import Ge, Interval

from pfavatar.avatar.photo_params import AppearanceConfig, PhotoParams, RefineConfig
from pfavatar.avatar.photo_rays import PERSON, PhotoSource, RayBatch, composite_rays
from pfavatar.avatar.surface_fill import SurfaceFill, seen_colours
from pfavatar.body.coverage import MAX_SIDE, redundant_photos, triangle_areas
from pfavatar.body.album_fit import AlbumFit
from pfavatar.body.outfit_regions import limb_labels
from pfavatar.body.model import Body, Pose
from pfavatar.body.posed_space import PosedSpace
from pfavatar.config import Count, NonNegative, NonNegativeInt, Positive
from pfavatar.errors import ConfigError
from pfavatar.io.images import read_image

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class AlbumConfig:
    """The album's own pixels as a loss (beyond the paper; TeCH does this for one image)."""

    enabled: bool = True  # photometric + silhouette loss on fitted album photos (false = ablation)
    resolution: NonNegativeInt = 0  # photos are used at this longer side (px); 0 = the working copy's own size
    samples_per_ray: Annotated[int, Ge(2)] = 48  # stratified samples along each ray, over the stretch where it passes near the posed body
    max_distance: Positive = 0.04  # samples farther than this from the posed body's surface are empty (m)
    dilate_px: NonNegativeInt = 2  # outside-mask pixels this close to the fitted body's silhouette are "unknown" (occluders)
    edge_margin: NonNegative = 0.0  # person pixels this close (m) to a seam of the fitted body (two limbs meeting, one part over another) teach the silhouette but no colour (0 = every pixel's colour)
    blur: NonNegative = 0.01  # each photo's person colours are averaged over a Gaussian of this radius (m at the body's depth) before they teach: the expected colour under the fit's few centimetres of registration error (0 = sharp)
    round_trip_tolerance: Positive = 0.02  # drop samples whose canonical point does not skin back within this (m)
    rays_per_step: Count = 1024  # photo rays rendered per training step
    photos_per_step: Count = 4  # photos a step's rays are drawn from (a step costs the same for any album size)
    background_fraction: Annotated[float, Interval(ge=0, lt=1)] = 0.3  # share of a step's rays from background pixels near the body
    colour_loss: Literal["l1", "l2"] = "l2"  # l2: the mean of conflicting photos (blends a misregistered pattern), l1: their median (sharper, picks one photo's misplaced stripe)
    photo_vote: Literal["area", "pixels"] = "area"  # area: each photo's samples weigh the body surface it shows, one vote per photo per unit of surface; pixels: every photo's samples count alike, so a close-up, whose pixels crowd onto a small part of the body, outvotes the full-body photos there
    close_ups: Literal["all", "head"] = "all"  # all: a face close-up (the fit's `facing.close_up`) teaches wherever its mask is; head: only on and near the fitted head (below the chin its fit rests on the neck and shoulders the detector guessed, 6-13 % of the image height off on synth5)
    photo_weight: NonNegative = 1.0  # weight of the photometric term on rendered person rays
    silhouette_weight: NonNegative = 2.0  # weight of the silhouette term
    opacity_weight: NonNegative = 0.0  # weight of the binary-opacity term (ray alpha pushed to 0 or 1)
    prior_weight: NonNegative = 1.0  # weight of keeping the density at the fitted body's prior (squared learned residual at the samples)
    surface_weight: NonNegative = 1.0  # weight of the surface-colour term (field colour at the canonical point a person pixel shows)
    surface_points_per_step: Count = 4096  # surface points of that term per step (and of the fill term)
    fill_weight: NonNegative = 0.0  # weight of holding the field's colour on surface no trained photo saw to the nearest seen colour of the same garment and limb (`pfavatar.avatar.surface_fill`; 0 = off)
    fill_smooth: NonNegative = 0.05  # seen colours are averaged over this radius (m) before they fill: a pattern's phase does not carry around the body, its mean colour does
    holdout: NonNegativeInt = 2  # usable photos left out of every album term (those whose surface the other photos see best, a face close-up only when nothing else can be) and scored by the render stage (0 = none)
    holdout_photos: tuple[str, ...] = ()  # the held-out photos by id, in place of that choice (it follows the fit: to compare two fits of one album on the same photos, name them); each must be a photo the fit uses
    appearance: AppearanceConfig = field(default_factory=AppearanceConfig)
    refine: RefineConfig = field(default_factory=RefineConfig)


def holdout_ids(fit: AlbumFit, photos: list[dict], results_root: Path, k: int) -> list[str]:
    """The `k` used photos the album term leaves out: those whose surface the other photos see
    best (`pfavatar.body.coverage.redundant_photos`), masks read at the coverage's size."""
    if not k:
        return []
    masks = {}
    for s in photos:
        W, H = int(s["width"]), int(s["height"])
        scale = min(1.0, MAX_SIDE / max(W, H))
        masks[s["id"]] = read_image(results_root / s["mask"], "gray", (max(1, round(W * scale)), max(1, round(H * scale))))
    return redundant_photos(fit, masks, k)


def named_holdout(ids: tuple[str, ...], fit: AlbumFit, samples_json: Path) -> list[str]:
    """`album.holdout_photos`, checked: each a photo of `samples_json` that the fit uses."""
    fits = fit.by_id()
    for i in ids:
        if i not in fits or not fits[i].used:
            why = "is not in the album" if i not in fits else f"is not used by the body fit ({fits[i].reason or 'not used'})"
            raise ConfigError(f"boothavatar.album.holdout_photos: photo {i!r} of {samples_json} {why}")
    return sorted(ids)


def photo_votes(sources: list[PhotoSource], mode: str) -> np.ndarray:
    """(P,) each photo's weight per colour sample, mean 1. A step draws the same number of
    samples from each photo it picks, so under `area` a photo's weight is the canonical surface
    area its person pixels show: every photo then has the same say per unit of body surface it
    saw (a close-up spreads its samples over the head and shoulders only)."""
    if mode == "pixels" or not sources:
        return np.ones(len(sources))
    area = np.array([triangle_areas(src.space.canonical_vertices, src.space.faces[np.unique(src.surface_face)]).sum()
                     for src in sources])
    return area / max(area.mean(), 1e-12)


NORMAL_SAMPLE = 2048  # body normals per photo that estimate its light's mean over the body


def normal_sample(src: PhotoSource) -> np.ndarray:
    """(NORMAL_SAMPLE, 3) of the body normals a photo's person pixels show (evenly spaced over them)."""
    n = src.surface_normal
    if not len(n):
        return np.zeros((NORMAL_SAMPLE, 3), np.float32)
    return n[np.linspace(0, len(n) - 1, NORMAL_SAMPLE).astype(int)].astype(np.float32)


@dataclass
class PhotoEntry:
    id: str
    source: PhotoSource
    image: np.ndarray  # working-resolution RGB (for the summary)
    mask: np.ndarray
    pose: Pose | None = None  # the fitted body pose (needed to refine it)


class AlbumTerm:
    """Fitted album photos and their ray sources."""

    def __init__(self, entries: list[PhotoEntry], report: list[dict], cfg: AlbumConfig, body: Body | None = None):
        """`body`: the fitted body (needed to refine the photos' poses)."""
        self.entries, self.report, self.cfg = entries, report, cfg
        self.device = torch.device("cpu")  # where `loss` computes (the trainer sets its own); rays are drawn on the host
        centres = np.array([e.source.posed.mean(0) for e in entries]).reshape(-1, 3)
        normals = np.array([normal_sample(e.source) for e in entries], np.float32).reshape(-1, NORMAL_SAMPLE, 3) if cfg.appearance.light else None
        self.params = PhotoParams(len(entries), centres, cfg.appearance, cfg.refine, body, [e.pose for e in entries], normals)
        self.joint_names = body.joint_names if body is not None else []
        self.vote = torch.as_tensor(photo_votes([e.source for e in entries], cfg.photo_vote), dtype=torch.float32)
        self.fill = None
        if cfg.fill_weight > 0 and body is not None and entries:
            colours, weight = seen_colours(len(body.vertices), body.faces.numpy(), [e.source for e in entries])
            self.fill = SurfaceFill(body, colours, weight, cfg.fill_smooth)
            log.info("surface fill: %.0f%% of the body's vertices seen by the trained photos, %d triangles filled",
                     100 * self.fill.seen_share, len(self.fill))

    def __len__(self) -> int:
        return sum(len(e.source.person_idx) for e in self.entries)

    def nbytes(self) -> int:
        return sum(e.source.nbytes() + e.image.nbytes + e.mask.nbytes for e in self.entries)

    @classmethod
    def build(cls, samples_json: Path, results_root: Path, fit: AlbumFit, cfg: AlbumConfig) -> "AlbumTerm":
        """Photos of samples.json that the fit marked usable, at `cfg.resolution`, less the held-out ones."""
        data = json.loads(Path(samples_json).read_text())
        fits = fit.by_id()
        body = fit.body
        photos = [s for s in data["samples"] if s.get("kind", "photo") == "photo"]
        usable = [s for s in photos if s["id"] in fits and fits[s["id"]].used]
        held = set(named_holdout(cfg.holdout_photos, fit, samples_json) if cfg.holdout_photos else
                   holdout_ids(fit, usable, results_root, cfg.holdout))
        face_limbs = limb_labels(body).numpy()[body.faces[:, 0]] if cfg.edge_margin > 0 else None
        head_faces = body.region_mask("head")[body.faces].all(1).numpy() if cfg.close_ups == "head" else None
        entries, report = [], []
        for s in photos:
            row = {"id": s["id"], "used": False}
            pf = fits.get(s["id"])
            W0, H0 = int(s["width"]), int(s["height"])
            scale = cfg.resolution / max(W0, H0) if cfg.resolution else 1.0
            W, H = max(8, round(W0 * scale)), max(8, round(H0 * scale))
            if pf is None or not pf.used:
                row["reason"] = "not in the body fit" if pf is None else f"body fit: {pf.reason or 'not used'}"
                report.append(row)
                continue
            if s["id"] in held:
                row.update(holdout=True, width=W, height=H, reason="held out: scored, never trained on")
                report.append(row)
                continue
            image = read_image(results_root / s["image"], "rgb", (W, H))
            mask = read_image(results_root / s["mask"], "gray", (W, H))
            space = PosedSpace.of(body, pf.pose, cfg.max_distance, cfg.round_trip_tolerance)
            keep = head_faces if head_faces is not None and pf.facing.get("close_up") else None
            src = PhotoSource(image, mask, pf.camera.resized(W, H), space, cfg.dilate_px, cfg.edge_margin, face_limbs, keep, cfg.blur)
            if not len(src.person_idx):
                row["reason"] = "no person pixel near the fitted body"
                report.append(row)
                continue
            if keep is not None:
                row["taught"] = "head"
            row.update(used=True, width=W, height=H, person_rays=int(len(src.person_idx)),
                       background_rays=int(len(src.background_idx)), mask_coverage=round(src.mask_coverage, 3))
            entries.append(PhotoEntry(s["id"], src, image, mask, pf.pose))
            report.append(row)
            log.info("album photo %s: %dx%d, %d person and %d background rays, %.0f%% of the mask near the body",
                     s["id"], W, H, len(src.person_idx), len(src.background_idx), 100 * src.mask_coverage)
        return cls(entries, report, cfg, body)

    def _chosen(self, generator: torch.Generator) -> list[int]:
        k = min(self.cfg.photos_per_step, len(self.entries))
        return torch.randperm(len(self.entries), generator=generator)[:k].tolist()

    def batch(self, generator: torch.Generator) -> tuple[RayBatch, torch.Tensor]:
        """Rays from `photos_per_step` photos drawn at random (person and background pixels), and
        each ray's photo (index into `entries`)."""
        cfg = self.cfg
        chosen = self._chosen(generator)
        per = max(1, cfg.rays_per_step // len(chosen))
        n_bg = int(round(per * cfg.background_fraction))
        parts, photo = [], []
        for i in chosen:
            src = self.entries[i].source
            pools = [(src.person_idx, per - n_bg), (src.background_idx, n_bg if len(src.background_idx) else 0)]
            idx = np.concatenate([pool[torch.randint(0, len(pool), (n,), generator=generator).numpy()]
                                  for pool, n in pools if n > 0])
            parts.append(src.rays(idx, cfg.samples_per_ray, generator, warp=self.params.warp(i), pose=self.params.pose_warp(i)))
            photo.append(torch.full((len(idx),), i, dtype=torch.long))
        batch = RayBatch(*(torch.cat([getattr(p, f) for p in parts]) for f in ("points", "valid", "deltas", "rgb", "label", "posed", "trusted", "normal")))
        return batch, torch.cat(photo)

    def _colour(self, diff: torch.Tensor) -> torch.Tensor:
        """Per-ray colour error of (N, 3) differences."""
        return diff.abs().sum(-1) if self.cfg.colour_loss == "l1" else diff.square().sum(-1)

    def _voted(self, err: torch.Tensor, photo: torch.Tensor) -> torch.Tensor:
        """The mean of per-sample errors `err` (N,), each weighted by its photo's vote (`photo_votes`)."""
        w = self.vote[photo].to(err.device)
        return (w * err).sum() / w.sum().clamp(min=1e-12)

    def _surface(self, field_fn, generator: torch.Generator) -> torch.Tensor | None:
        """The surface-colour term: the field's colour at canonical surface points, through each
        photo's colour transform, against the photo's colour where its (refined) camera sees them
        (in its refined pose)."""
        n = max(1, self.cfg.surface_points_per_step // self.cfg.photos_per_step)
        refine = self.cfg.refine
        pts, target, photo, normal = [], [], [], []
        for i in self._chosen(generator):
            src = self.entries[i].source
            if not len(src.surface_points):
                continue
            sample = src.surface(n, generator)
            rgb = sample.rgb
            if refine.enabled or refine.pose:
                posed = self.params.refined_surface(i, sample.posed, sample.face, sample.bary)
                rgb = src.colour_at(self.params.project(i, src.camera, posed))
            pts.append(sample.canonical)
            target.append(rgb)
            photo.append(torch.full((n,), i, dtype=torch.long))
            normal.append(sample.normal)
        if not pts:
            return None
        dev, photo = self.device, torch.cat(photo)
        colour = self.params.colour(photo.to(dev), field_fn(torch.cat(pts).to(dev))[1].float(), normal=torch.cat(normal).to(dev))
        return self._voted(self._colour(colour - torch.cat(target).to(dev)), photo)

    def loss(self, field_fn, generator: torch.Generator) -> dict[str, torch.Tensor]:
        """Photometric (person pixels, over a random background), silhouette, opacity, prior and
        surface-colour terms on a ray batch, and the priors of the photos' colour transforms
        (`appearance`), camera (`camera`) and pose corrections (`pose`), already weighted."""
        dev = self.device
        b, photo = self.batch(generator)
        n, S = b.valid.shape
        flat = b.points.reshape(-1, 3)
        vf = b.valid.reshape(-1)  # selected on the host, so the device never has to report a count
        pts = flat[vf].to(dev)
        sigma = torch.zeros(flat.shape[0], device=dev)
        rgb = torch.zeros(flat.shape[0], 3, device=dev)
        if vf.any():
            s, c = field_fn(pts)
            where = (vf.nonzero()[:, 0].to(dev),)
            sigma = sigma.index_put(where, s.float())
            rgb = rgb.index_put(where, c.float())
        color, alpha = composite_rays(sigma.view(n, S), rgb.view(n, S, 3), b.deltas.to(dev))
        color = self.params.colour(photo.to(dev), color, alpha, b.normal.to(dev))
        bg = torch.rand(1, 3, generator=generator).to(dev)
        person = b.label == PERSON
        coloured = person & b.trusted
        over = color + (1 - alpha[:, None]) * bg
        photometric = self._voted(self._colour(over - b.rgb.to(dev))[coloured], photo[coloured]) if coloured.any() else alpha.sum() * 0
        silhouette = ((alpha - person.float().to(dev)) ** 2).mean()
        a = alpha.clamp(1e-4, 1 - 1e-4)
        opacity = -(a * a.log() + (1 - a) * (1 - a).log()).mean()
        terms = {"photo": photometric, "silhouette": silhouette, "opacity": opacity}
        if self.cfg.prior_weight > 0 and vf.any():
            terms["prior"] = field_fn.density_residual(pts).float().square().mean()
        if self.cfg.surface_weight > 0:
            surface = self._surface(field_fn, generator)
            if surface is not None:
                terms["surface"] = surface
        if self.fill is not None and len(self.fill):
            pts, target = self.fill.sample(self.cfg.surface_points_per_step, generator)
            terms["fill"] = self._colour(field_fn(pts.to(dev))[1].float() - target.to(dev)).mean()
        if self.cfg.appearance.mode != "off":
            terms["appearance"] = self.cfg.appearance.weight * self.params.colour_prior()
        if self.cfg.refine.enabled:
            terms["camera"] = self.params.camera_prior()
        if self.cfg.refine.pose:
            terms["pose"] = self.params.pose_prior()
        return terms

    def photo_params(self) -> list[dict]:
        """Per trained photo: its colour transform and, when refined, its refined `w2c` (the intrinsics
        are the fit's) and pose, and how much each changed."""
        rows = []
        with torch.no_grad():
            M, bias = self.params.colour_matrices(), getattr(self.params, "colour_bias", None)
            lights = self.params.lights() if self.cfg.appearance.light else None
            for i, e in enumerate(self.entries):
                row = {"id": e.id, "colour_matrix": M[i].tolist(), "colour_bias": bias[i].tolist() if bias is not None else [0.0] * 3}
                if self.cfg.appearance.light:
                    row["light"] = lights[i]
                if self.cfg.refine.enabled:
                    w2c, change = self.params.refined_w2c(i, e.source.camera)
                    row.update(w2c=w2c.tolist(), **change)
                if self.cfg.refine.pose:
                    pose, change_deg = self.params.poses.refined(i)
                    row.update(pose=pose.to_json(self.joint_names), pose_change_deg=round(change_deg, 3))
                rows.append(row)
        return rows
