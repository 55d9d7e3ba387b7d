"""Album body fit: one body shape for the whole album, a pose and a camera per photo.

Fitted to each photo's OpenPose-18 keypoints and person mask, so that a photo's pixels land on
the right points of the canonical body (BoothAvatar's album term) and downstream stages can
pose the avatar like the photos.

Stages, all batched over the album's photos in one Adam loop each:

1. camera only, from `yaw_starts` facing hypotheses per photo (the facing direction is
   ambiguous in 2D), on the keypoints;
2. camera + body pose, on the keypoints; the best hypothesis per photo is kept;
3. `refine_rounds` rounds of camera + pose + the shared shape, on keypoints and silhouettes.
   The shape enters through a local linearisation of the body model (finite differences of
   the canonical vertices, joints and keypoints per shape parameter), rebuilt around the new
   shape after each round: exact to first order and cheap, for any backend.

The silhouette term is a two-sided chamfer in pixels, differentiable without a rasterizer:
projected body vertices outside the mask pay their distance to it (a distance transform),
mask contour pixels pay their distance to the nearest projected vertex. Pixels beyond the
image border are unknown (truncated photos), and both sides are robust (Geman-McClure) so an
occluder costs a bounded amount. Losses are in units of the person's 2D size.

Cameras use the photo's focal length when known (EXIF), else `fov_deg`. Absolute size is not
observable (a taller body farther away projects the same), so the shape starts from, and is
pulled towards, a typical adult of the subject's class word (`BodyModel.typical_shape`) over
any shape the user configured; shape steps are taken in metres of mean vertex motion, since
the parameters differ a hundredfold in effect.

Joints that are not fitted keep the canonical rotation, so their transform equals their
parent's: skinning weights are collapsed onto the fitted joints and their ancestors, which is
exact and keeps the kinematic chain short.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Annotated, Literal

import cv2
import numpy as np
import torch
from annotated_types import Ge, Interval

from pfavatar.body import kinematics as kin
from pfavatar.body.camera import Camera, look_at, orbit_eye
from pfavatar.body.facing import SurfaceColours, consensus_choice, mirrored, surface_colours
from pfavatar.body.model import NUM_BODY_KP, Body, BodyModel, CanonicalPose, Pose
from pfavatar.body.raster import rasterize
from pfavatar.config import Count, Fraction, NonNegative, NonNegativeInt, Positive

log = logging.getLogger(__name__)

STATURE_SCALE = 0.005  # m: a stature this far from the given height costs as much as a photo's whole keypoint term

# Joints whose rotations are fitted (semantic names, see pfavatar.body.model.SEMANTIC_JOINTS).
# The pelvis is left out: its rotation is the camera's.
FIT_JOINTS = (
    "spine1", "spine2", "spine3", "neck", "head", "l_collar", "l_shoulder", "l_elbow", "l_wrist",
    "r_collar", "r_shoulder", "r_elbow", "r_wrist", "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle",
)


@dataclass(frozen=True)
class FitConfig:
    """Album body fit: shared shape + per-photo pose and camera."""

    source: Literal["fitted", "ground_truth"] = "fitted"  # ground_truth: a synthetic album's true poses/cameras/shape (the oracle)
    height_m: Annotated[float, Interval(ge=0, le=2.6)] = 0.0  # the person's stature, crown to sole (m), held by the fit; 0 = unknown (fitted). Set by subjects.<s>.height_m
    given: Literal["nothing", "stature", "shape"] = "nothing"  # what a synthetic album's ground truth gives a fitted run: its stature as typed (to the cm), or its whole body shape
    fov_deg: Annotated[float, Interval(gt=5, lt=150)] = 50.0  # vertical field of view assumed when a photo gives no focal length (degrees)
    yaw_starts: Count = 4  # facing hypotheses per photo (evenly spaced)
    mirror_hypotheses: bool = True  # also try each photo's keypoints with left and right swapped (detectors often swap them on back views)
    hypothesis_margin: NonNegative = 0.5  # hypotheses whose keypoint loss is within this fraction of the best are decided by the album's colours
    max_colour_disagreement: Positive = 2.0  # photos whose colours disagree with the other photos' on the shared surface by more than this x the album's median are dropped
    global_iters: NonNegativeInt = 60  # Adam iterations on the camera only
    pose_iters: NonNegativeInt = 150  # then on camera + body pose (keypoints)
    refine_iters: NonNegativeInt = 120  # per refinement round: camera + pose (+ shape) on keypoints and silhouettes
    refine_rounds: NonNegativeInt = 2  # refinement rounds (the linearised shape model is rebuilt between rounds; 0 = keypoints only)
    fit_shape: bool = True  # fit the shared body shape (false: keep body.shape over the typical adult)
    lr: Positive = 0.03  # Adam learning rate (cosine-decayed)
    shape_lr: Positive = 0.002  # Adam learning rate of the shape, in metres of mean vertex motion per step
    pose_prior: NonNegative = 0.02  # weight of the squared pose-parameter prior
    shape_prior: NonNegative = 0.02  # weight of the squared distance of the shape from its configured value
    silhouette_weight: NonNegative = 1.0  # weight of the silhouette chamfer relative to the keypoint term
    silhouette_vertices: Annotated[int, Ge(100)] = 2500  # body vertices projected for the silhouette term
    contour_points: Count = 300  # mask contour pixels per photo in the silhouette term
    mask_resolution: Annotated[int, Ge(32)] = 256  # longer side at which masks are compared (px)
    robust_scale: Positive = 0.3  # Geman-McClure scale of keypoint residuals, in units of the person's 2D size
    silhouette_scale: Positive = 0.05  # Geman-McClure scale of silhouette distances, in units of the person's 2D size
    min_confidence: Fraction = 0.3  # keypoints below this confidence are ignored
    min_keypoints: Annotated[int, Interval(ge=1, le=18)] = 6  # photos with fewer usable keypoints are not fitted
    max_error: Positive = 0.05  # photos whose mean keypoint error exceeds this fraction of the person's height are dropped
    min_silhouette_iou: Fraction = 0.6  # photos whose fitted body overlaps the mask less than this are dropped
    shape_step: Positive = 0.05  # finite-difference step of the shape linearisation
    seed: NonNegativeInt = 0  # seed of the vertex and contour subsets of the silhouette term


@dataclass
class PhotoInput:
    """What the fit sees of one photo: keypoints (18, 3) x, y, confidence in pixels of (width, height)."""

    id: str
    keypoints: np.ndarray
    width: int
    height: int
    mask: np.ndarray | None = None  # person mask (any size, same aspect), > 0.5 = person
    image: np.ndarray | None = None  # the photo, RGB in [0, 1] (any size, same aspect): decides the facing by colour
    focal_px: float | None = None  # focal length in pixels at (width, height), e.g. from EXIF


@dataclass
class PhotoFit:
    id: str
    pose: Pose | None  # body pose (rotations relative to the canonical pose); None when not fitted
    camera: Camera | None  # at the photo's (width, height)
    keypoint_error: float = float("nan")  # mean keypoint error / person height in the image
    keypoint_error_px: float = float("nan")
    keypoints_used: int = 0
    silhouette_iou: float = float("nan")  # fitted body vs person mask
    facing: dict = field(default_factory=dict)  # the chosen facing hypothesis, and how far its colours are from the other photos'
    used: bool = False
    reason: str = ""

    def to_json(self, body: Body) -> dict:
        row = {"id": self.id, "fitted": self.pose is not None, "used": self.used, "keypoints": self.keypoints_used}
        if self.pose is not None:
            row.update(camera=self.camera.to_json(), width=self.camera.width, height=self.camera.height,
                       pose=self.pose.to_json(body.joint_names), keypoint_error=round(self.keypoint_error, 5),
                       keypoint_error_px=round(self.keypoint_error_px, 3), silhouette_iou=round(self.silhouette_iou, 4),
                       facing=self.facing)
        if self.reason:
            row["reason"] = self.reason
        return row


@dataclass
class AlbumFit:
    body: Body  # the fitted canonical body (shared shape)
    photos: list[PhotoFit]
    source: str = "fitted"
    stature: dict = field(default_factory=dict)  # {"value_m", "given_m", "source": given | fitted | ground_truth}

    def to_json(self) -> dict:
        return {"source": self.source, "body": self.body.to_json(), "stature": self.stature,
                "photos": [p.to_json(self.body) for p in self.photos]}

    def by_id(self) -> dict[str, PhotoFit]:
        return {p.id: p for p in self.photos}

    @classmethod
    def from_json(cls, d: dict, model: BodyModel) -> "AlbumFit":
        """Read back `to_json` (or a synthetic album's ground-truth record) with the body model it names."""
        b = d["body"]
        if b["model"] != model.name:
            raise ValueError(f"the fit is of body model {b['model']!r}, the config asks for {model.name!r}")
        body = model.build(b["shape"], CanonicalPose(**b["canonical"]))
        photos = []
        for r in d["photos"]:
            fitted = r.get("fitted", True)
            photos.append(PhotoFit(
                r["id"], Pose.from_json(r["pose"], body.joint_names) if fitted else None,
                Camera.from_json(r["camera"]) if fitted else None,
                keypoint_error=_num(r.get("keypoint_error")), keypoint_error_px=_num(r.get("keypoint_error_px")),
                keypoints_used=int(r.get("keypoints", 0)), silhouette_iou=_num(r.get("silhouette_iou")),
                used=bool(r.get("used", fitted)), reason=r.get("reason", ""), facing=r.get("facing") or {}))
        return cls(body, photos, d.get("source", "fitted"), d.get("stature") or {})


def _num(v) -> float:
    return float("nan") if v is None else float(v)


def silhouette(body: Body, pose: Pose, camera: Camera) -> np.ndarray:
    """(H, W) bool silhouette of the posed body mesh seen by `camera`."""
    with torch.no_grad():
        return rasterize(camera, body.pose(pose).vertices, body.faces).mask.numpy()


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 0.0


class _Rig:
    """The body reduced to what the fit needs, differentiable in pose and (linearised) shape."""

    def __init__(self, model: BodyModel, body: Body, names: list[str], cfg: FitConfig, vertex_idx: np.ndarray):
        self.body, self.names = body, names
        fit_idx = [body.joint_index(n) for n in FIT_JOINTS]
        keep = set(fit_idx)
        for j in list(keep):
            while body.parents[j] >= 0:
                j = body.parents[j]
                keep.add(j)
        self.sub = sorted(keep)
        remap = {j: i for i, j in enumerate(self.sub)}
        self.parents = [remap[body.parents[j]] if body.parents[j] >= 0 else -1 for j in self.sub]
        self.fit_slots = torch.tensor([remap[j] for j in fit_idx])
        collapse = []  # each joint -> its nearest kept ancestor (itself when kept)
        for j in range(body.num_joints):
            a = j
            while a not in keep:
                a = body.parents[a]
            collapse.append(remap[a])
        collapse = torch.tensor(collapse)
        J, S = body.num_joints, len(self.sub)
        dense = torch.zeros(len(body.vertices), J).scatter_add_(1, body.skin_indices, body.skin_weights)
        to_sub = torch.zeros(J, S).index_put_((torch.arange(J), collapse), torch.ones(J), accumulate=True)
        kpv, kpj = body.kp_vertex[:NUM_BODY_KP], body.kp_joint[:NUM_BODY_KP]
        A_kp = (kpv @ dense + kpj) @ to_sub
        self.A_kp = (A_kp / A_kp.sum(1, keepdim=True).clamp(min=1e-8)).double()
        self.vidx = torch.as_tensor(vertex_idx)
        self.A_v = (dense[self.vidx] @ to_sub).double()
        self.base_shape = dict(body.shape)
        y = body.vertices[:, 1]
        self.ends = torch.stack([y.argmax(), y.argmin()])  # crown and sole vertices
        # linearisation around the current shape: value + J @ delta
        geo = self._geometry(body)
        grads = []
        for n in names:
            s = dict(self.base_shape)
            step = cfg.shape_step if s[n] + cfg.shape_step <= 1.0 else -cfg.shape_step
            s[n] = s[n] + step
            g = self._geometry(model.build(s, body.canonical_pose))
            grads.append([(gi - g0) / step for gi, g0 in zip(g, geo)])
        self.geo = geo
        self.jac = [torch.stack([g[k] for g in grads]) if grads else None for k in range(len(geo))]  # (P, N, 3) each

    def _geometry(self, body: Body) -> list[torch.Tensor]:
        kp, _ = body.keypoints()
        return [body.vertices[self.vidx].double(), body.joints[self.sub].double(), kp.double(),
                body.vertices[self.ends].double()]

    def stature(self, delta: torch.Tensor | None) -> torch.Tensor:
        """Crown-to-sole height of the linearised canonical body."""
        ends = self.canonical(delta)[3]
        return ends[0, 1] - ends[1, 1]

    def canonical(self, delta: torch.Tensor | None) -> list[torch.Tensor]:
        if delta is None or self.jac[0] is None:
            return self.geo
        return [g + torch.einsum("p,pnc->nc", delta, j) for g, j in zip(self.geo, self.jac)]

    def posed(self, pose: torch.Tensor, delta: torch.Tensor | None = None, with_vertices: bool = True):
        """pose (B, 3 * len(FIT_JOINTS)) -> (keypoints (B, 18, 3), vertices (B, Nv, 3) or None)."""
        verts, heads, kp, _ = self.canonical(delta)
        B = pose.shape[0]
        rot = torch.zeros(B, len(self.sub), 3, dtype=pose.dtype).index_copy(1, self.fit_slots, pose.view(B, -1, 3))
        G = kin.forward_kinematics(rot, torch.zeros(B, 3, dtype=pose.dtype), heads, self.parents)
        T_kp = torch.einsum("kj,bjmn->bkmn", self.A_kp, G)
        kp_posed = (T_kp[..., :3, :3] @ kp[None, ..., None])[..., 0] + T_kp[..., :3, 3]
        if not with_vertices:
            return kp_posed, None
        T_v = torch.einsum("vj,bjmn->bvmn", self.A_v, G)
        return kp_posed, (T_v[..., :3, :3] @ verts[None, ..., None])[..., 0] + T_v[..., :3, 3]

    def to_pose(self, vector: np.ndarray) -> Pose:
        rot = torch.zeros(self.body.num_joints, 3)
        idx = torch.tensor([self.body.joint_index(n) for n in FIT_JOINTS])
        return Pose(rot.index_copy(0, idx, torch.as_tensor(vector, dtype=torch.float32).view(-1, 3)), torch.zeros(3))


def _gm(r2: torch.Tensor, scale: float) -> torch.Tensor:
    """Geman-McClure of squared residuals r2, scaled so it behaves like r2 near zero."""
    s2 = scale * scale
    return r2 * s2 / (r2 + s2)


class _Silhouettes:
    """Per-photo silhouette targets at the mask resolution: outside-distance maps and contour points."""

    def __init__(self, photos: list[PhotoInput], cfg: FitConfig, rng: np.random.Generator):
        self.maps, self.contours, self.scales, self.present = [], [], [], []
        for p in photos:
            scale = cfg.mask_resolution / max(p.width, p.height)
            self.scales.append(scale)
            if p.mask is None:
                self.present.append(False)
                self.maps.append(torch.zeros(1, 1, 2, 2, dtype=torch.float64))
                self.contours.append(torch.zeros(0, 2, dtype=torch.float64))
                continue
            W, H = max(8, round(p.width * scale)), max(8, round(p.height * scale))
            m = (cv2.resize(np.asarray(p.mask, np.float32), (W, H), interpolation=cv2.INTER_AREA) > 0.5).astype(np.uint8)
            dist = cv2.distanceTransform(1 - m, cv2.DIST_L2, 5).astype(np.float64)
            self.maps.append(torch.from_numpy(dist)[None, None])
            cnts, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            pts = np.concatenate([c[:, 0] for c in cnts]) if cnts else np.zeros((0, 2), int)
            inner = (pts[:, 0] > 1) & (pts[:, 1] > 1) & (pts[:, 0] < W - 2) & (pts[:, 1] < H - 2)  # the frame is no contour
            pts = pts[inner]
            if len(pts) > cfg.contour_points:
                pts = pts[rng.choice(len(pts), cfg.contour_points, replace=False)]
            self.contours.append(torch.from_numpy(pts.astype(np.float64) + 0.5))
            self.present.append(bool(m.any()))

    def loss(self, b: int, pix: torch.Tensor, size2d: float, scale: float) -> torch.Tensor:
        """Chamfer of projected vertices `pix` (N, 2, photo pixels) against photo b's mask."""
        if not self.present[b]:
            return pix.sum() * 0
        s = self.scales[b]
        q = pix * s
        dmap = self.maps[b]
        H, W = dmap.shape[-2:]
        grid = torch.stack([q[:, 0] / W * 2 - 1, q[:, 1] / H * 2 - 1], -1)[None, None]
        outside = torch.nn.functional.grid_sample(dmap, grid, align_corners=False, padding_mode="zeros")[0, 0, 0]
        inside_img = (q[:, 0] >= 0) & (q[:, 1] >= 0) & (q[:, 0] < W) & (q[:, 1] < H)
        norm = size2d * s
        term = _gm((outside / norm).square(), scale)[inside_img].mean() if inside_img.any() else pix.sum() * 0
        c = self.contours[b]
        if len(c):
            d2 = torch.cdist(c, q).amin(1).square() / norm**2
            term = term + _gm(d2, scale).mean()
        return term


def fit_album(model: BodyModel, shape: dict[str, float], canonical: CanonicalPose, photos: list[PhotoInput],
              cfg: FitConfig, class_word: str = "") -> AlbumFit:
    """Fit the shared shape and every photo's pose and camera. The fit starts from, and its
    prior is centred on, `shape` over the model's typical adult of `class_word`."""
    body = model.build({**model.typical_shape(class_word), **shape}, canonical)
    if cfg.height_m:
        body = hold_stature(model, body, cfg.height_m)
    names = [n for n in model.shape_names() if n in body.shape] if cfg.fit_shape and cfg.refine_rounds else []
    rng = np.random.default_rng(cfg.seed)
    vidx = np.sort(rng.choice(len(body.vertices), min(cfg.silhouette_vertices, len(body.vertices)), replace=False))
    rig = _Rig(model, body, names, cfg, vidx)
    usable = [i for i, p in enumerate(photos) if int((np.asarray(p.keypoints)[:, 2] >= cfg.min_confidence).sum()) >= cfg.min_keypoints]
    out = [PhotoFit(p.id, None, None, reason="too few keypoints") for p in photos]
    if not usable:
        return AlbumFit(body, out, stature=_stature_record(body, cfg))
    sel = [photos[i] for i in usable]
    S, N = cfg.yaw_starts, len(sel)
    H = S * (2 if cfg.mirror_hypotheses else 1)  # hypothesis h: yaw start h % S, keypoints mirrored when h >= S
    kp_given = torch.tensor(np.stack([p.keypoints for p in sel]), dtype=torch.float64)
    kp_hyp = torch.stack([mirrored(kp_given) if h >= S else kp_given for h in range(H)], 1).reshape(N * H, 18, 3)
    conf_hyp = torch.where(kp_hyp[..., 2] >= cfg.min_confidence, kp_hyp[..., 2], torch.zeros_like(kp_hyp[..., 2]))
    wh = torch.tensor([(p.width, p.height) for p in sel], dtype=torch.float64)
    f = torch.tensor([p.focal_px if p.focal_px else 0.5 * p.height / math.tan(math.radians(cfg.fov_deg) / 2) for p in sel],
                     dtype=torch.float64)
    with torch.no_grad():
        canon_kp = rig.canonical(None)[2]
    centre = canon_kp.mean(0).numpy()

    # ---- stages 1-2: keypoints, all hypotheses ----
    rep = lambda t: t.repeat_interleave(H, 0)  # noqa: E731
    kp, conf, whB, fB = kp_hyp, conf_hyp, rep(wh), rep(f)
    rot0, trans0, size2d = [], [], []
    for b in range(N * H):
        vis = conf[b] > 0
        pts2, pts3 = kp[b, vis, :2], canon_kp[vis]
        ext2 = float((pts2.max(0).values - pts2.min(0).values).norm())
        ext3 = float((pts3.max(0).values - pts3.min(0).values).norm())
        dist = float(fB[b]) * ext3 / max(ext2, 1.0)
        w2c = look_at(orbit_eye(360.0 * (b % H % S) / S, 0.0, dist, centre), centre)
        c2 = pts2.mean(0).numpy()
        w2c[0, 3] += (c2[0] - float(whB[b, 0]) / 2) * dist / float(fB[b])
        w2c[1, 3] += (c2[1] - float(whB[b, 1]) / 2) * dist / float(fB[b])
        rot0.append(w2c[:3, :3])
        trans0.append(w2c[:3, 3])
        size2d.append(max(float(pts2[:, 1].max() - pts2[:, 1].min()), ext2 * 0.5, 1.0))
    rot0 = torch.tensor(np.stack(rot0))
    trans = torch.tensor(np.stack(trans0), requires_grad=True)
    drot = torch.zeros(N * H, 3, dtype=torch.float64, requires_grad=True)
    pose = torch.zeros(N * H, 3 * len(FIT_JOINTS), dtype=torch.float64, requires_grad=True)
    size2d = torch.tensor(size2d, dtype=torch.float64)

    def project(pts, R, t, fb, whb):
        cam = pts @ R.transpose(1, 2) + t[:, None]
        z = cam[..., 2].clamp(min=1e-3)
        return cam[..., :2] / z[..., None] * fb[:, None, None] + whb[:, None] / 2

    def kp_loss(kp_pix, kp_t, conf_t, size_t):
        r2 = ((kp_pix - kp_t[..., :2]).norm(dim=-1) / size_t[:, None]).square()
        return (conf_t * _gm(r2, cfg.robust_scale)).sum(1) / conf_t.sum(1).clamp(min=1e-6)

    def stage_loss(with_pose: bool):
        j, _ = rig.posed(pose, with_vertices=False)
        per = kp_loss(project(j, kin.rotvec_to_matrix(drot) @ rot0, trans, fB, whB), kp, conf, size2d)
        if with_pose:
            per = per + cfg.pose_prior * 1e-2 * pose.square().sum(1)
        return per

    for params, iters, with_pose in (([drot, trans], cfg.global_iters, False), ([drot, trans, pose], cfg.pose_iters, True)):
        _adam(params, cfg.lr, iters, lambda: stage_loss(with_pose).sum())
    with torch.no_grad():
        losses = stage_loss(True).view(N, H)
        R_hyp = (kin.rotvec_to_matrix(drot) @ rot0).view(N, H, 3, 3)
    best = _choose_facing(rig, sel, losses, R_hyp, trans.detach().view(N, H, 3), pose.detach().view(N, H, -1), f, cfg, S)
    pick = torch.arange(N) * H + best
    kp_all, conf_all = kp_hyp[pick], conf_hyp[pick]
    R_best = (kin.rotvec_to_matrix(drot) @ rot0)[pick].detach()
    trans = trans[pick].detach().clone().requires_grad_(True)
    pose = pose[pick].detach().clone().requires_grad_(True)
    size2d = size2d[pick]
    drot = torch.zeros(N, 3, dtype=torch.float64, requires_grad=True)

    # ---- stage 3: shape + silhouettes ----
    sils = _Silhouettes(sel, cfg, rng)
    shape = dict(body.shape)
    prior_centre = torch.tensor([shape[n] for n in names], dtype=torch.float64)  # the starting shape is the prior
    lo = torch.tensor([model.shape_range(n)[0] for n in names], dtype=torch.float64)
    hi = torch.tensor([model.shape_range(n)[1] for n in names], dtype=torch.float64)
    for rnd in range(cfg.refine_rounds):
        if rnd > 0:
            body = model.build(shape, body.canonical_pose)
            rig = _Rig(model, body, names, cfg, vidx)
        base = torch.tensor([shape[n] for n in names], dtype=torch.float64)
        # optimise in metres of mean vertex motion: parameters differ in effect by 100x
        sens = rig.jac[0].norm(dim=-1).mean(1).clamp(min=0.05) if names else torch.ones(0, dtype=torch.float64)
        z = torch.zeros(len(names), dtype=torch.float64, requires_grad=True)

        def full_loss():
            value = torch.minimum(torch.maximum(base + z / sens, lo), hi)
            j, v = rig.posed(pose, value - base if names else None)
            R = kin.rotvec_to_matrix(drot) @ R_best
            per = kp_loss(project(j, R, trans, f, wh), kp_all, conf_all, size2d)
            per = per + cfg.pose_prior * 1e-2 * pose.square().sum(1)
            vpix = project(v, R, trans, f, wh)
            sil = torch.stack([sils.loss(b, vpix[b], float(size2d[b]), cfg.silhouette_scale) for b in range(N)])
            total = (per + cfg.silhouette_weight * sil).sum()
            if cfg.height_m and names:
                total = total + N * ((rig.stature(value - base) - cfg.height_m) / STATURE_SCALE).square()
            return total + N * cfg.shape_prior * (value - prior_centre).square().sum()

        _adam([drot, trans, pose], cfg.lr * 0.5, cfg.refine_iters, full_loss, extra=([z], cfg.shape_lr))
        new = torch.minimum(torch.maximum(base + z.detach() / sens, lo), hi)
        shape.update({n: float(v) for n, v in zip(names, new)})
        log.info("refinement round %d: shape %s", rnd + 1, {n: round(shape[n], 3) for n in names})
        R_best = (kin.rotvec_to_matrix(drot) @ R_best).detach()  # keep the camera rotation found so far
        drot = torch.zeros(N, 3, dtype=torch.float64, requires_grad=True)
    if names:
        body = model.build(shape, body.canonical_pose)
        if cfg.height_m:
            body = hold_stature(model, body, cfg.height_m)
        rig = _Rig(model, body, [], cfg, vidx)

    # ---- report ----
    with torch.no_grad():
        R = kin.rotvec_to_matrix(drot) @ R_best
        j, _ = rig.posed(pose, with_vertices=False)
        err_px = (project(j, R, trans, f, wh) - kp_all[..., :2]).norm(dim=-1)
    fits = []
    for n, i in enumerate(usable):
        p = photos[i]
        w = conf_all[n]
        e_px = float((err_px[n] * w).sum() / w.sum())
        rel = e_px / float(size2d[n])
        cam = _camera(R[n], trans[n].detach(), float(f[n]), p)
        fits.append(PhotoFit(p.id, rig.to_pose(pose[n].detach().numpy()), cam, rel, e_px, int((w > 0).sum()),
                             facing={"hypothesis": int(best[n]) % S, "mirrored": bool(best[n] >= S)}))
    disagreement = _colour_disagreement(body, sel, fits, cfg)
    typical = float(np.nanmedian(disagreement)) if np.isfinite(disagreement).any() else float("nan")
    for n, (i, fit) in enumerate(zip(usable, fits)):
        p, rel, cam = photos[i], fit.keypoint_error, fit.camera
        if np.isfinite(disagreement[n]) and typical > 0:
            fit.facing["colour_disagreement"] = round(float(disagreement[n] / typical), 3)
        if p.mask is not None:
            small = cam.resized(*_mask_size(p, cfg))
            m = cv2.resize(np.asarray(p.mask, np.float32), (small.width, small.height), interpolation=cv2.INTER_AREA) > 0.5
            fit.silhouette_iou = iou(silhouette(body, fit.pose, small), m)
        if rel > cfg.max_error:
            fit.reason = f"keypoint fit error {rel:.3f} > max_error {cfg.max_error}"
        elif fit.facing.get("colour_disagreement", 0.0) > cfg.max_colour_disagreement:
            fit.reason = (f"its colours disagree with the other photos' on the body ({fit.facing['colour_disagreement']:.2f} x the "
                          f"album's median > max_colour_disagreement {cfg.max_colour_disagreement}): a facing no hypothesis explains")
        elif p.mask is not None and fit.silhouette_iou < cfg.min_silhouette_iou:
            fit.reason = f"silhouette IoU {fit.silhouette_iou:.2f} < min_silhouette_iou {cfg.min_silhouette_iou}"
        fit.used = not fit.reason
        out[i] = fit
    return AlbumFit(body, out, stature=_stature_record(body, cfg))


def _camera(R: torch.Tensor, t: torch.Tensor, f: float, p: PhotoInput) -> Camera:
    w2c = np.eye(4)
    w2c[:3, :3] = R.numpy()
    w2c[:3, 3] = t.numpy()
    return Camera(K=torch.tensor([[f, 0, p.width / 2], [0, f, p.height / 2], [0, 0, 1]], dtype=torch.float32),
                  w2c=torch.as_tensor(w2c, dtype=torch.float32), width=p.width, height=p.height)


def _photo_colours(body: Body, pose: Pose, camera: Camera, p: PhotoInput, cfg: FitConfig) -> SurfaceColours:
    """The photo's colours on the posed body, at the mask resolution."""
    W, H = _mask_size(p, cfg)
    image = cv2.resize(np.asarray(p.image, np.float32), (W, H), interpolation=cv2.INTER_AREA)
    mask = cv2.resize(np.asarray(p.mask, np.float32), (W, H), interpolation=cv2.INTER_AREA) > 0.5
    with torch.no_grad():
        return surface_colours(body.pose(pose).vertices, body.faces, camera.resized(W, H), image, mask)


def _coloured(photos: list[PhotoInput]) -> bool:
    """The colour consensus needs every photo's image and mask, and a few photos."""
    return len(photos) >= 3 and all(p.image is not None and p.mask is not None for p in photos)


def _choose_facing(rig: "_Rig", photos: list[PhotoInput], losses: torch.Tensor, R: torch.Tensor, t: torch.Tensor,
                   pose: torch.Tensor, f: torch.Tensor, cfg: FitConfig, S: int) -> torch.Tensor:
    """Per photo, the hypothesis (N,) the fit goes on with: the keypoint loss's best, unless
    hypotheses within `hypothesis_margin` of it paint colours that clearly agree better with the
    other photos' (`pfavatar.body.facing`). The detector's own left and right are trusted
    unless swapping them fits the keypoints better by that margin, or the colours say so."""
    best = losses[:, :S].argmin(1)
    if losses.shape[1] > S:
        swapped_fits = losses[:, S:].amin(1) * (1 + cfg.hypothesis_margin) < losses[:, :S].amin(1)
        best = torch.where(swapped_fits, S + losses[:, S:].argmin(1), best)
    if not _coloured(photos):
        return best
    candidates, index = [], []
    for n, p in enumerate(photos):
        close = (losses[n] <= losses[n, best[n]] * (1 + cfg.hypothesis_margin) + 1e-6).nonzero()[:, 0].tolist()
        order = [int(best[n])] + [h for h in close if h != int(best[n])]
        index.append(order)
        candidates.append([_photo_colours(rig.body, rig.to_pose(pose[n, h].numpy()), _camera(R[n, h], t[n, h], float(f[n]), p), p, cfg)
                           for h in order])
    picks, _ = consensus_choice(candidates, unknown=cfg.max_colour_disagreement)
    for n, k in enumerate(picks):
        if k:
            log.info("photo %s: facing hypothesis %d%s chosen by colour over the keypoints' %d", photos[n].id,
                     index[n][k] % S, " (left/right swapped)" * (index[n][k] >= S), int(best[n]) % S)
    return torch.tensor([index[n][k] for n, k in enumerate(picks)])


def _colour_disagreement(body: Body, photos: list[PhotoInput], fits: list[PhotoFit], cfg: FitConfig) -> np.ndarray:
    """Each fitted photo's colour disagreement with the others' on the shared surface (NaN where unknown)."""
    if not _coloured(photos):
        return np.full(len(fits), np.nan)
    colours = [[_photo_colours(body, fit.pose, fit.camera, p, cfg)] for p, fit in zip(photos, fits)]
    return np.array(consensus_choice(colours)[1])


def _stature_record(body: Body, cfg: FitConfig) -> dict:
    return {"value_m": round(body.stature, 4), "given_m": cfg.height_m or None,
            "source": "given" if cfg.height_m else "fitted"}


def hold_stature(model: BodyModel, body: Body, height_m: float, tolerance: float = 0.001, iters: int = 8) -> Body:
    """`body` with its stature parameter solved (secant steps inside the parameter's range) so
    that its stature is `height_m`; every other shape parameter is kept. A height the parameter
    cannot reach ends at the nearest end of its range, with a warning."""
    name = model.stature_parameter()
    lo, hi = model.shape_range(name)
    clamp = lambda v: min(max(v, lo), hi)  # noqa: E731
    x0, f0 = body.shape[name], body.stature - height_m
    x1 = clamp(x0 + 0.05 * (hi - lo) * (-1 if f0 > 0 else 1))
    best = body
    for _ in range(iters):
        if abs(best.stature - height_m) <= tolerance or x1 == x0:
            break
        cand = model.build({**body.shape, name: x1}, body.canonical_pose)
        f1 = cand.stature - height_m
        if abs(f1) < abs(best.stature - height_m):
            best = cand
        if f1 == f0:
            break
        x0, f0, x1 = x1, f1, clamp(x1 - f1 * (x1 - x0) / (f1 - f0))
    if abs(best.stature - height_m) > tolerance:
        log.warning("a stature of %.3f m is out of the body model's reach: the closest is %.3f m (%s = %.3f)",
                    height_m, best.stature, name, best.shape[name])
    else:
        log.info("stature held at %.4f m (given %.3f m): %s = %.4f", best.stature, height_m, name, best.shape[name])
    return best


def _mask_size(p: PhotoInput, cfg: FitConfig) -> tuple[int, int]:
    s = cfg.mask_resolution / max(p.width, p.height)
    return max(8, round(p.width * s)), max(8, round(p.height * s))


def _adam(params, lr: float, iters: int, loss_fn, extra: tuple[list, float] | None = None) -> None:
    groups = [{"params": params, "lr": lr}]
    if extra is not None:
        groups.append({"params": extra[0], "lr": extra[1]})
    opt = torch.optim.Adam(groups)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, max(1, iters), eta_min=0.02 * lr)
    for _ in range(iters):
        opt.zero_grad()
        loss_fn().backward()
        opt.step()
        sched.step()
