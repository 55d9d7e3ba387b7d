"""Album body fit: one body shape for the whole album, a pose and a camera per photo.

Fitted to each photo's OpenPose-18 keypoints and person mask, so that a photo's pixels land on
the right points of the canonical body (BoothAvatar's album term) and downstream stages can
pose the avatar like the photos.

Stages, all batched over the album's photos in one Adam loop each:

1. camera only, from `yaw_starts` facing hypotheses per photo (the facing direction is
   ambiguous in 2D), on the keypoints;
2. camera + body pose, on the keypoints; the best hypothesis per photo is kept;
3. `refine_rounds` rounds of camera + pose + the shared shape, on keypoints and silhouettes
   (the shape through the linearised body of `pfavatar.body.fit_rig`);
4. with `fit_girth`, the body's girth parameter set from the masks' area (`pfavatar.body.girth`:
   the chamfer leaves the width to the pose errors, the area does not).

Poses are anatomical: elbows and knees are hinges and every joint pays for leaving its range
(`pfavatar.body.fit_rig`), which removes most of the depth flips one photo allows.

The image terms (keypoints, a silhouette chamfer, the direction a detected face points, which
turns the head where the face keypoints cannot: BlazePose draws a frontal face on a profile,
optionally the detector's 3D bone directions) are in `pfavatar.body.fit_terms`, the choice
between facing hypotheses by the album's colours in `pfavatar.body.fit_facing`. In a face
close-up the detector extrapolates the neck, shoulders and ears of a body cut off below the
shoulders and the keypoints shrink the head, so there the
refinement holds the face's projected width to the detected face box's, the guessed neck and
shoulders are left out (`close_up_shoulders`: fitted to them, the torso turns away from the face
to look as narrow), and the photo is judged by its mask rather than by its keypoint error.

Cameras use the photo's focal length when known (EXIF), else `fov_deg`. Keypoints hardly see a
camera's pitch in a photo cut off at the knees or the waist (the body leaning toward the camera
projects alike), nor its roll where the spine can bend sideways, so priors of a hand-held camera
may hold it at a typical height above the body's ground there, and level. Absolute size is not
observable in a photo (a taller body farther away projects the same), so the shape starts from,
and is pulled towards, a typical adult of the subject's class word (`BodyModel.typical_shape`)
over any shape the user configured; a given `height_m` holds its stature. Without one, the
album's cameras give it: fitted at the typical adult's stature, a tall person's cameras stand
low against the body, and phones are held at about the same height whoever they photograph, so
the album is fitted again holding the stature that puts them there (`unknown_stature: cameras`;
`typical` holds the typical adult's, and a free fit stays within millimetres of it). Shape steps are taken in metres of
mean vertex motion, since the parameters differ a hundredfold in effect.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import Annotated, Literal

import cv2
import numpy as np
import torch
from annotated_types import Ge, Interval

from pfavatar.body import kinematics as kin
from pfavatar.body.album_fit import AlbumFit, PhotoFit, PhotoInput
from pfavatar.body.camera import Camera, look_at, orbit_eye
from pfavatar.body.detector_convention import SHOULDER_WIDENING, widened_shoulders
from pfavatar.body.facing import mirrored
from pfavatar.body.fit_facing import choose_facing, colour_disagreement, head_facing_angles, rule_out_facing_away
from pfavatar.body.fit_rig import FitRig
from pfavatar.body.fit_terms import (Silhouettes, direction_loss, iou, keypoint_loss, mask_size, photo_camera, project,
                                     ray_frame_to_camera, silhouette,
                                     world_direction_loss)
from pfavatar.body.girth import GirthView, fit_girth
from pfavatar.body.model import Body, BodyModel, CanonicalPose
from pfavatar.body.stature import doubts_given, hold_stature, stature_from_cameras, stature_record
from pfavatar.body.world import FRONT, UP
from pfavatar.config import Count, Fraction, NonNegative, NonNegativeInt, Positive
from pfavatar.pose.openpose import HIPS

log = logging.getLogger(__name__)

FACE_VERTICES = 200  # face vertices the face-box term projects (appended to the silhouette's vertex subset when an album has a close-up)
ANKLES = (10, 13)  # OpenPose-18
BELOW_SHOULDERS = (3, 4, 6, 7, 8, 9, 10, 11, 12, 13)  # OpenPose-18 elbows, wrists, hips, knees, ankles
NECK_SHOULDERS = (1, 2, 5)  # OpenPose-18 neck, right and left shoulder
# The detected face's direction (the normal of its eye line and forehead-chin line) points this
# far below the head joint's front: on the synthetic albums val_1-12 (not synth5), 9-10 degrees
# in the median of close-up, upper-body and knees-up photos, its yaw unbiased.
FACE_TILT_DEG = 9.0
FACE_FRONT = np.cos(np.radians(FACE_TILT_DEG)) * FRONT - np.sin(np.radians(FACE_TILT_DEG)) * UP
STATURE_SCALE = 0.005  # m: a stature this far from the given height costs as much as a photo's whole keypoint term


@dataclass(frozen=True)
class FitConfig:
    """Album body fit: shared shape + per-photo pose and camera."""

    source: Literal["fitted", "ground_truth", "ground_truth_placement", "ground_truth_articulation"] = "fitted"  # ground_truth: a synthetic album's true poses/cameras/shape (the oracle); ground_truth_placement / _articulation: the fit with each photo's camera-to-pelvis placement / joint rotations from the truth (`pfavatar.synth.truth_parts`)
    height_m: Annotated[float, Interval(ge=0, le=2.6)] = 0.0  # the person's stature, crown to sole (m), held by the fit; 0 = unknown (see unknown_stature). Set by subjects.<s>.height_m
    given: Literal["nothing", "stature", "shape"] = "nothing"  # what a synthetic album's ground truth gives a fitted run: its stature as typed (to the cm), or its whole body shape
    unknown_stature: Literal["cameras", "typical", "fitted"] = "cameras"  # without height_m: cameras = fit at the typical adult's stature, read the stature off how high the fitted cameras stand (a phone held by someone else is near camera_height_m whoever it photographs; a mirror selfie's, at the chest, follows the person's height: for a selfie album give height_m or use typical; `pfavatar.body.stature.stature_from_cameras`) and fit again holding it; typical = hold the typical adult's; fitted = let the fit move it from there (it stays within millimetres)
    stature_prior_sd: Positive = 0.1  # spread of log stature around the typical adult that the cameras' estimate is weighed against (on the calibration albums cal_1-24 the estimate's error was least at 0.1: 4.4 % rms against 12.3 % for the typical adult)
    fov_deg: Annotated[float, Interval(gt=5, lt=150)] = 50.0  # vertical field of view assumed when a photo gives no focal length (degrees)
    yaw_starts: Count = 4  # facing hypotheses per photo (evenly spaced)
    mirror_hypotheses: bool = True  # also try each photo's keypoints with left and right swapped (detectors often swap them on back views)
    hypothesis_margin: NonNegative = 0.5  # hypotheses whose keypoint loss is within this fraction of the best are decided by the album's colours
    colour_min_turn_deg: Annotated[float, Interval(ge=0, le=180)] = 90.0  # ... if they turn the body at least this far from the keypoints' best (a depth flip, which keypoints cannot see)
    face_away_deg: Annotated[float, Interval(ge=90, le=180)] = 160.0  # a photo that shows the face (pose stage) is not fitted with the head facing farther than this from its camera (the head, which turns on the neck, not the pelvis; 180 = no such rule)
    max_colour_disagreement: Positive = 2.0  # photos whose colours disagree with the other photos' on the shared surface by more than this x the album's median are dropped
    global_iters: NonNegativeInt = 60  # Adam iterations on the camera only
    pose_iters: NonNegativeInt = 150  # then on camera + body pose (keypoints)
    refine_iters: NonNegativeInt = 120  # per refinement round: camera + pose (+ shape) on keypoints and silhouettes
    refine_rounds: NonNegativeInt = 2  # refinement rounds (the linearised shape model is rebuilt between rounds; 0 = keypoints only)
    fit_shape: bool = True  # fit the shared body shape (false: keep body.shape over the typical adult)
    lr: Positive = 0.03  # Adam learning rate (cosine-decayed)
    shape_lr: Positive = 0.002  # Adam learning rate of the shape, in metres of mean vertex motion per step
    pose_prior: NonNegative = 0.02  # weight of the squared pose-parameter prior
    joint_limit_weight: NonNegative = 10.0  # weight of the squared excess (radians) of a joint over its anatomical range (0 = no limits)
    joint_limit_margin_deg: NonNegative = 10.0  # how far past the anatomical ranges a joint may go for free (degrees)
    twist_prior: NonNegative = 0.001  # weight of the squared turn of the chest against the pelvis (radians, about the vertical): without it a stride seen at an angle fits as well by a turned pelvis
    fit_girth: bool = False  # after the refinement, the girth parameter (Anny's weight) moved until the fitted bodies cover as much of the photos as their masks (the median area ratio; `pfavatar.body.girth`); off: on synth5 it predicted the held-out photos 0.07 dB worse
    shape_prior: NonNegative = 0.02  # weight of the squared distance of the shape from its configured value
    silhouette_weight: NonNegative = 1.0  # weight of the silhouette chamfer relative to the keypoint term: the keypoints leave the shape and the turn open (they even prefer a wrong shape), the mask does not; a heavier chamfer hugs the masks and places the photos' colours worse
    silhouette_vertices: Annotated[int, Ge(100)] = 2500  # body vertices projected for the silhouette term
    contour_points: Count = 300  # mask contour pixels per photo in the silhouette term
    mask_resolution: Annotated[int, Ge(32)] = 256  # longer side at which masks are compared (px)
    robust_scale: Positive = 0.3  # Geman-McClure scale of keypoint residuals, in units of the person's 2D size
    roll_weight: NonNegative = 0.0  # weight of the squared sine of each camera's roll against the body's vertical: phones are held level and the person stands, so the body's sideways lean in a photo is mostly a wrong roll, which keypoints leave free where the spine can bend (0 = off)
    camera_height_m: Annotated[float, Ge(0)] = 1.35  # typical height of a hand-held camera above the ground (m), the centre of the camera-height prior
    camera_height_sd: Positive = 0.2  # spread of that prior (m)
    camera_height_weight: NonNegative = 0.0  # weight of the squared z-score of each camera's height above the body's ground, in photos that show neither ankle and are no face close-up (taken at the face, whatever the stature): there it sets the camera's pitch, which the keypoints hardly see (0 = off)
    close_up_shoulders: bool = False  # fit a face close-up to the detector's neck and shoulders (false: they only place its start, its face keypoints, face box and mask fit it: the detector draws a cut-off body's shoulders 8-15 cm in, which turns the fitted torso against the head)
    face_direction_weight: NonNegative = 0.03  # the posed head turned to the direction the detected face points (pose stage's face.direction): a robust chord between them, beside the keypoint term (0 = off)
    face_direction_scale: Positive = 0.5  # Geman-McClure scale of that chord (0.5 = 29 degrees)
    face_refit_deg: Annotated[float, Interval(ge=0, le=180)] = 45.0  # a photo whose fitted head ends farther than this from where its detected face points is fitted again from every facing hypothesis with the chord's scale widened to face_refit_scale, and the new fit kept where its head ends nearer the face: past its scale the chord gives up on the face, and keypoints that the detector drew frontal keep the head frontal (180 = never)
    face_refit_scale: Positive = 1.0  # the chord's scale in that refit (1.0 = 60 degrees)
    face_box_weight: NonNegative = 1.0  # in a face close-up (no keypoint below the shoulders: the detector extrapolates the neck and shoulders of a body cut off there), the face's projected width is held to the detected face box's: squared log of their ratio (0 = off)
    world_weight: NonNegative = 0.0  # weight of the detector's 3D bone directions (BlazePose world keypoints, photos showing both hips) beside the keypoint term, to decide what 2D leaves open, a limb's depth or the body's turn; 0.01, about the ratio of their noises (2D residuals ~2 % of the person's size, 3D directions ~15 degrees off), was neutral on synth5 (0 = 2D only)
    shoulder_widening: NonNegative = SHOULDER_WIDENING  # the detector draws a turned chest's shoulders this much x |sin 2 turn| x the torso's 2D length farther apart than they project; the model's projected shoulders are widened alike before the comparison (`pfavatar.body.detector_convention`), else the fit turns such bodies squarer to the camera (0 = off)
    world_scale: Positive = 0.5  # Geman-McClure scale of a bone's direction error (chord between unit vectors; 0.5 = 29 degrees)
    silhouette_scale: Positive = 0.05  # Geman-McClure scale of silhouette distances, in units of the person's 2D size
    min_confidence: Fraction = 0.3  # keypoints below this confidence are ignored
    min_keypoints: Annotated[int, Interval(ge=1, le=18)] = 6  # photos with fewer usable keypoints are not fitted
    max_error: Positive = 0.05  # photos whose mean keypoint error exceeds this fraction of the person's height are dropped
    min_silhouette_iou: Fraction = 0.65  # photos whose fitted body overlaps the mask less than this are dropped
    shape_step: Positive = 0.05  # finite-difference step of the shape linearisation
    seed: NonNegativeInt = 0  # seed of the vertex and contour subsets of the silhouette term


@dataclass
class _Batch:
    """Rows (photos, or photos x facing hypotheses) of one fit loop: targets, and the camera
    and pose being optimised (the camera rotation is `drot` applied to `R0`)."""

    kp: torch.Tensor  # (B, 18, 3) keypoints
    world: torch.Tensor  # (B, 18, 3) the detector's 3D keypoints, camera axes (zero: none)
    conf: torch.Tensor  # (B, 18) their weights (0 below min_confidence)
    wh: torch.Tensor  # (B, 2) photo size
    f: torch.Tensor  # (B,) focal length (px)
    size2d: torch.Tensor  # (B,) the person's size in the photo (px): the unit of the losses
    R0: torch.Tensor  # (B, 3, 3)
    trans: torch.Tensor  # (B, 3), trained
    pose: torch.Tensor  # (B, FitRig.num_params), trained
    drot: torch.Tensor  # (B, 3), trained
    face_w: torch.Tensor | None = None  # (B,) a face close-up's detected face width (px), 0 elsewhere (the refinement's face-box term, and the camera-height prior skips close-ups)
    face_dir: torch.Tensor | None = None  # (B, 3) which way the detected face points, camera axes (zero: none)
    face_scale: torch.Tensor | None = None  # (B,) the face chord's Geman-McClure scale per row (set with face_dir)

    def face_vertices(self) -> int:
        """How many of the rig's vertices, at the end of its subset, are the face-box term's."""
        return FACE_VERTICES if self.face_w is not None and bool((self.face_w > 0).any()) else 0

    def rotation(self) -> torch.Tensor:
        return kin.rotvec_to_matrix(self.drot) @ self.R0

    def select(self, rows: torch.Tensor) -> "_Batch":
        """The chosen rows, their cameras and poses as found so far."""
        return _Batch(self.kp[rows], self.world[rows], self.conf[rows], self.wh[rows], self.f[rows], self.size2d[rows],
                      self.rotation()[rows].detach(), self.trans[rows].detach().clone().requires_grad_(True),
                      self.pose[rows].detach().clone().requires_grad_(True), _zeros(len(rows), 3),
                      None if self.face_w is None else self.face_w[rows], None if self.face_dir is None else self.face_dir[rows],
                      None if self.face_scale is None else self.face_scale[rows])

    def put(self, row: int, other: "_Batch", k: int) -> None:
        """Row `row` becomes row `k` of `other` (targets, camera and pose alike)."""
        with torch.no_grad():
            for name in ("kp", "world", "conf", "wh", "f", "size2d", "R0", "trans", "pose", "drot", "face_w", "face_dir", "face_scale"):
                mine, theirs = getattr(self, name), getattr(other, name)
                if mine is not None and theirs is not None:
                    mine[row] = theirs[k]

    def settle(self) -> None:
        """Fold the rotation step into R0 (the next loop starts from the camera found so far)."""
        self.R0 = self.rotation().detach()
        self.drot = _zeros(len(self.R0), 3)


def _zeros(*size: int) -> torch.Tensor:
    return torch.zeros(*size, dtype=torch.float64, requires_grad=True)


def fit_album(model: BodyModel, shape: dict[str, float], canonical: CanonicalPose, photos: list[PhotoInput],
              cfg: FitConfig, class_word: str = "") -> AlbumFit:
    """Fit the shared shape and every photo's pose and camera. The fit starts from, and its
    prior is centred on, `shape` over the model's typical adult of `class_word`; an unknown
    stature is read off the first fit's cameras and the album fitted again holding it
    (`unknown_stature: cameras`), and a given one is checked against them."""
    first = _fit_once(model, shape, canonical, photos, cfg, class_word)
    if cfg.height_m:
        estimate = _cameras_stature(first, cfg)
        if estimate is not None:
            first.stature["cameras"] = estimate
            if doubts_given(first.stature):
                log.warning("the given height %.2f m is far from the %.2f m that %d photos' camera heights imply: check it "
                            "(a typo, or photos taken from unusual heights)", cfg.height_m, estimate["cameras_m"], estimate["photos"])
        return first
    if cfg.unknown_stature != "cameras" or not (cfg.fit_shape and cfg.refine_rounds):
        return first
    estimate = _cameras_stature(first, cfg)
    if estimate is None:
        log.info("stature: too few photos show a camera's height to read it off: the fitted %.3f m stays", first.body.stature)
        return first
    log.info("stature from %d cameras' heights: %.3f m (alone %.3f m, weight %.2f against the typical %.3f m); fitting again holding it",
             estimate["photos"], estimate["value_m"], estimate["cameras_m"], estimate["weight"], first.body.stature)
    second = _fit_once(model, shape, canonical, photos, replace(cfg, height_m=estimate["value_m"]), class_word)
    second.stature = {**stature_record(second.body, 0.0), "source": "cameras", "cameras": estimate}
    return second


def _cameras_stature(fit: AlbumFit, cfg: FitConfig) -> dict | None:
    """`stature_from_cameras` for a fit: its used photos' cameras, face close-ups aside."""
    heights = [float(f.camera.center[1]) for f in fit.photos if f.used and not f.facing.get("close_up")]
    return stature_from_cameras(fit.body.stature, heights, cfg.camera_height_m, cfg.camera_height_sd, cfg.stature_prior_sd)


def _fit_once(model: BodyModel, shape: dict[str, float], canonical: CanonicalPose, photos: list[PhotoInput],
              cfg: FitConfig, class_word: str) -> AlbumFit:
    """One fit of the whole album (`fit_album`), its stature given, held (`unknown_stature:
    typical`) or free (any other)."""
    body = model.build({**model.typical_shape(class_word), **shape}, canonical)
    if cfg.height_m:
        body = hold_stature(model, body, cfg.height_m)
    names = [n for n in model.shape_names() if n in body.shape] if cfg.fit_shape and cfg.refine_rounds else []
    held = cfg.height_m or (body.stature if cfg.unknown_stature == "typical" and names else 0.0)
    rng = np.random.default_rng(cfg.seed)
    vidx = np.sort(rng.choice(len(body.vertices), min(cfg.silhouette_vertices, len(body.vertices)), replace=False))
    usable = [i for i, p in enumerate(photos) if int((np.asarray(p.keypoints)[:, 2] >= cfg.min_confidence).sum()) >= cfg.min_keypoints]
    face_w = _close_up_face_widths([photos[i] for i in usable], cfg)
    if (face_w > 0).any():  # the face-box term's vertices follow the silhouette's
        face = body.region_mask("face").nonzero()[:, 0].numpy()
        vidx = np.concatenate([vidx, face[np.linspace(0, len(face) - 1, FACE_VERTICES).round().astype(int)]])
    rig = FitRig(model, body, names, cfg.shape_step, vidx)
    out = [PhotoFit(p.id, None, None, reason="too few keypoints") for p in photos]
    girth: dict = {}
    if usable:
        sel = [photos[i] for i in usable]
        batch, best, ruled = _facing_fit(rig, sel, face_w, cfg.face_direction_scale, cfg)
        sils = Silhouettes([p.mask for p in sel], [(p.width, p.height) for p in sel], cfg.mask_resolution, cfg.contour_points, rng)
        body, rig = _refine(model, body, rig, names, batch, sils, held, cfg)
        refit = _refit_faces(rig, sel, batch, best, ruled, face_w, cfg)
        fits = _report(rig, sel, batch, best, ruled, refit, cfg)
        if cfg.fit_girth and model.girth_parameter() in names:
            body, girth = fit_girth(model, body, _girth_views(sel, fits, batch.face_w > 0, cfg), held)
        _judge(body, sel, fits, batch.face_w > 0, cfg)
        for i, fit in zip(usable, fits):
            out[i] = fit
    return AlbumFit(body, out, stature=stature_record(body, cfg.height_m, held, shape_given=not cfg.fit_shape and bool(shape)),
                    girth=girth)


def _facing_fit(rig: FitRig, photos: list[PhotoInput], face_w: torch.Tensor, face_scale: float,
                cfg: FitConfig) -> tuple[_Batch, torch.Tensor, torch.Tensor]:
    """Stages 1-2 from every facing hypothesis of each photo, the face chord at `face_scale`:
    the chosen rows (one per photo), the hypothesis each chose (N,) and how many hypotheses its
    detected face ruled out (N,)."""
    N, H = len(photos), cfg.yaw_starts * (2 if cfg.mirror_hypotheses else 1)
    hyp = _hypotheses(rig, photos, cfg)
    hyp.face_w = face_w.repeat_interleave(H)
    hyp.face_dir = _face_directions(photos, hyp.f.view(N, H)[:, 0]).repeat_interleave(H, 0)
    hyp.face_scale = torch.full((N * H,), face_scale, dtype=torch.float64)
    if not cfg.close_up_shoulders:  # after the start, which they place at the right distance
        hyp.conf[:, list(NECK_SHOULDERS)] *= (hyp.face_w == 0)[:, None]
    losses = _fit_keypoints(rig, hyp, cfg).view(N, H)
    with torch.no_grad():
        R = hyp.rotation()
        angles = head_facing_angles(rig, hyp.pose, R, hyp.trans).view(N, H)
        losses, ruled = rule_out_facing_away(losses, angles, photos, cfg.face_away_deg)
        best = choose_facing(rig, photos, losses, R.view(N, H, 3, 3), hyp.trans.view(N, H, 3),
                             hyp.pose.view(N, H, -1), hyp.f.view(N, H)[:, 0], cfg.yaw_starts, cfg.hypothesis_margin,
                             cfg.max_colour_disagreement, cfg.mask_resolution, cfg.colour_min_turn_deg)
    return hyp.select(torch.arange(N) * H + best), best, ruled


def _girth_views(photos: list[PhotoInput], fits: list[PhotoFit], close_up: torch.Tensor, cfg: FitConfig) -> list[GirthView]:
    """The fitted photos with a mask, face close-ups aside (their fit rests on guessed shoulders),
    at the mask resolution."""
    views = []
    for p, fit, cu in zip(photos, fits, close_up.tolist()):
        if p.mask is None or cu:
            continue
        views.append(GirthView(fit.pose, *_mask_view(p, fit, cfg)))
    return views


def _mask_view(photo: PhotoInput, fit: PhotoFit, cfg: FitConfig) -> tuple[Camera, np.ndarray]:
    """The photo's fitted camera and its person mask (bool), both at the mask resolution."""
    small = fit.camera.resized(*mask_size(photo.width, photo.height, cfg.mask_resolution))
    m = cv2.resize(np.asarray(photo.mask, np.float32), (small.width, small.height), interpolation=cv2.INTER_AREA) > 0.5
    return small, m


def _hypotheses(rig: FitRig, photos: list[PhotoInput], cfg: FitConfig) -> _Batch:
    """Each photo x each facing hypothesis (row n * H + h): yaw start h % yaw_starts, keypoints
    mirrored when h >= yaw_starts; the camera placed so the canonical body covers the keypoints."""
    S, N = cfg.yaw_starts, len(photos)
    H = S * (2 if cfg.mirror_hypotheses else 1)
    given = torch.tensor(np.stack([p.keypoints for p in photos]), dtype=torch.float64)
    kp = torch.stack([mirrored(given) if h >= S else given for h in range(H)], 1).reshape(N * H, 18, 3)
    # the detector's 3D only where it sees the trunk (both hips): in a close-up it extrapolates the
    # body; swapping left and right turns a front view into a back view, so the depth flips too
    world3 = torch.tensor(np.stack([p.world if p.world is not None and (np.asarray(p.keypoints)[list(HIPS), 2] >= cfg.min_confidence).all()
                                    else np.zeros((18, 3)) for p in photos]), dtype=torch.float64)
    back = mirrored(world3) * torch.tensor([1.0, 1.0, -1.0], dtype=torch.float64)
    world = torch.stack([back if h >= S else world3 for h in range(H)], 1).reshape(N * H, 18, 3)
    conf = torch.where(kp[..., 2] >= cfg.min_confidence, kp[..., 2], torch.zeros_like(kp[..., 2]))
    wh = torch.tensor([(p.width, p.height) for p in photos], dtype=torch.float64).repeat_interleave(H, 0)
    f = torch.tensor([p.focal_px if p.focal_px else 0.5 * p.height / math.tan(math.radians(cfg.fov_deg) / 2) for p in photos],
                     dtype=torch.float64).repeat_interleave(H, 0)
    with torch.no_grad():
        canon_kp = rig.canonical(None)[2]
    centre = canon_kp.mean(0).numpy()
    rot0, trans0, size2d = [], [], []
    for b in range(N * H):
        vis = conf[b] > 0
        pts2, pts3 = kp[b, vis, :2], canon_kp[vis]
        ext2 = float((pts2.max(0).values - pts2.min(0).values).norm())
        ext3 = float((pts3.max(0).values - pts3.min(0).values).norm())
        dist = float(f[b]) * ext3 / max(ext2, 1.0)
        w2c = look_at(orbit_eye(360.0 * (b % H % S) / S, 0.0, dist, centre), centre)
        c2 = pts2.mean(0).numpy()
        w2c[0, 3] += (c2[0] - float(wh[b, 0]) / 2) * dist / float(f[b])
        w2c[1, 3] += (c2[1] - float(wh[b, 1]) / 2) * dist / float(f[b])
        rot0.append(w2c[:3, :3])
        trans0.append(w2c[:3, 3])
        size2d.append(max(float(pts2[:, 1].max() - pts2[:, 1].min()), ext2 * 0.5, 1.0))
    return _Batch(kp, world, conf, wh, f, torch.tensor(size2d, dtype=torch.float64), torch.tensor(np.stack(rot0)),
                  torch.tensor(np.stack(trans0), requires_grad=True), _zeros(N * H, FitRig.num_params), _zeros(N * H, 3))


def _pose_terms(rig: FitRig, params: torch.Tensor, cfg: FitConfig) -> torch.Tensor:
    """(B,) the pose's prior and joint-limit costs."""
    margin = math.radians(cfg.joint_limit_margin_deg)
    return (cfg.pose_prior * 1e-2 * params.square().sum(1) + cfg.joint_limit_weight * rig.limit_excess(params, margin)
            + cfg.twist_prior * rig.spine_twist(params).square())


def _camera_terms(b: _Batch, R: torch.Tensor, cfg: FitConfig) -> torch.Tensor:
    """(B,) the priors of a hand-held camera: level (its roll against the body's vertical, which
    the fit holds upright: the pelvis's rotation is the camera's) and held at a typical height
    above the ground (only where the photo shows neither ankle: keypoints down to the feet show
    the pitch, and a face close-up is taken at the face)."""
    up = R[:, :, 1]  # the world's vertical in camera axes
    cost = cfg.roll_weight * up[:, 0].square() / (up[:, 0].square() + up[:, 1].square()).clamp(min=1e-9)
    if cfg.camera_height_weight:
        height = -(R.transpose(1, 2) @ b.trans[:, :, None])[:, 1, 0]
        z = (height - cfg.camera_height_m) / cfg.camera_height_sd
        face = b.face_w > 0 if b.face_w is not None else torch.zeros_like(z, dtype=torch.bool)
        feet = (b.conf[:, list(ANKLES)] > 0).any(1)  # the legs' foreshortening shows the pitch
        cost = cost + cfg.camera_height_weight * z.square() * ~(face | feet)
    return cost


def _detector_pixels(rig: FitRig, j: torch.Tensor, G: torch.Tensor, b: _Batch, R: torch.Tensor, cfg: FitConfig) -> torch.Tensor:
    """(B, 18, 2) where the detector would draw keypoints `j` (B, 18, 3), posed by transforms `G`,
    seen through rotations `R`: their projections, the shoulders of a turned chest widened
    (`pfavatar.body.detector_convention`)."""
    pix = project(j, R, b.trans, b.f, b.wh)
    if not cfg.shoulder_widening:
        return pix
    chest = R @ rig.joint_rotation(G, "spine3") @ torch.as_tensor(FRONT, dtype=R.dtype)
    return widened_shoulders(pix, chest, cfg.shoulder_widening)


def _image_terms(rig: FitRig, j: torch.Tensor, G: torch.Tensor, b: _Batch, R: torch.Tensor, cfg: FitConfig) -> torch.Tensor:
    """(B,) the keypoint term of joints `j` (B, J, 3), posed by transforms `G`, seen through
    rotations `R`, the camera priors, the posed head's facing against the detected face's, and
    the detector's 3D bone directions against theirs in the camera frame (rotation only: a
    direction does not move with the camera)."""
    per = keypoint_loss(_detector_pixels(rig, j, G, b, R, cfg), b.kp, b.conf, b.size2d, cfg.robust_scale) + _camera_terms(b, R, cfg)
    if cfg.face_direction_weight and b.face_dir is not None:
        per = per + cfg.face_direction_weight * direction_loss(_head_front(rig, G, R), b.face_dir, b.face_scale)
    if cfg.world_weight:
        per = per + cfg.world_weight * world_direction_loss(j @ R.transpose(1, 2), b.world, b.conf, cfg.world_scale)
    return per


def _head_front(rig: FitRig, G: torch.Tensor, R: torch.Tensor) -> torch.Tensor:
    """(B, 3) the posed head's front in camera axes, of transforms `G` seen through rotations `R`."""
    return R @ rig.joint_rotation(G, "head") @ torch.as_tensor(FACE_FRONT, dtype=R.dtype)


def _face_off_deg(rig: FitRig, b: _Batch) -> torch.Tensor | None:
    """(B,) degrees between each row's posed head and the direction its detected face points
    (NaN without one); None when no photo has a face direction."""
    if b.face_dir is None:
        return None
    with torch.no_grad():
        _, _, G = rig.posed(b.pose, with_vertices=False)
        cos = (_head_front(rig, G, b.rotation()) * b.face_dir).sum(-1).clamp(-1, 1)
    return torch.where(b.face_dir.abs().sum(-1) > 0, torch.rad2deg(torch.acos(cos)), torch.nan)


def _refit_faces(rig: FitRig, photos: list[PhotoInput], b: _Batch, best: torch.Tensor, ruled: torch.Tensor,
                 face_w: torch.Tensor, cfg: FitConfig) -> dict[int, float]:
    """Fit again, from every facing hypothesis, each photo whose head ends more than
    `face_refit_deg` from its detected face, with the face chord's scale widened to
    `face_refit_scale`, and keep the new fit where its head ends nearer the face; the other
    photos stay as they are. `b`, `best` and `ruled` are updated in place; returns {row: how far
    off the head was (degrees)} for the photos refitted."""
    off = _face_off_deg(rig, b)
    if off is None or not cfg.face_direction_weight or cfg.face_refit_deg >= 180:
        return {}
    rows = (torch.nan_to_num(off, nan=0.0) > cfg.face_refit_deg).nonzero()[:, 0].tolist()
    if not rows:
        return {}
    sub_photos = [photos[n] for n in rows]
    sub, sub_best, sub_ruled = _facing_fit(rig, sub_photos, face_w[rows], cfg.face_refit_scale, cfg)
    sils = Silhouettes([p.mask for p in sub_photos], [(p.width, p.height) for p in sub_photos], cfg.mask_resolution,
                       cfg.contour_points, np.random.default_rng(cfg.seed))
    _adam([sub.drot, sub.trans, sub.pose], cfg.lr * 0.5, cfg.refine_iters, lambda: _refine_loss(rig, sub, sils, None, cfg))
    sub.settle()
    new_off = _face_off_deg(rig, sub)
    before = {}
    for k, n in enumerate(rows):
        better = bool(new_off[k] < off[n])
        log.info("photo %s: head %.0f degrees from its detected face; refitted with the face term's scale %.2f: %.0f degrees (%s)",
                 photos[n].id, float(off[n]), cfg.face_refit_scale, float(new_off[k]), "kept" if better else "not kept")
        if better:
            b.put(n, sub, k)
            best[n], ruled[n] = sub_best[k], sub_ruled[k]
            before[n] = float(off[n])
    return before


def _fit_keypoints(rig: FitRig, b: _Batch, cfg: FitConfig) -> torch.Tensor:
    """Stages 1-2: the camera, then camera and pose, on the keypoints; returns each row's loss."""
    def loss(with_pose: bool) -> torch.Tensor:
        j, _, G = rig.posed(b.pose, with_vertices=False)
        per = _image_terms(rig, j, G, b, b.rotation(), cfg)
        return per + _pose_terms(rig, b.pose, cfg) if with_pose else per

    for params, iters, with_pose in (([b.drot, b.trans], cfg.global_iters, False), ([b.drot, b.trans, b.pose], cfg.pose_iters, True)):
        _adam(params, cfg.lr, iters, lambda: loss(with_pose).sum())
    with torch.no_grad():
        return loss(True)


def _refine(model: BodyModel, body: Body, rig: FitRig, names: list[str], b: _Batch, sils: Silhouettes,
            held: float, cfg: FitConfig) -> tuple[Body, FitRig]:
    """Stage 3: rounds of camera + pose + shared shape on keypoints and silhouettes; returns the
    refined body (its stature held at `held` m unless 0) and a rig of it."""
    shape = dict(body.shape)
    prior_centre = torch.tensor([shape[n] for n in names], dtype=torch.float64)  # the starting shape is the prior
    lo = torch.tensor([model.shape_range(n)[0] for n in names], dtype=torch.float64)
    hi = torch.tensor([model.shape_range(n)[1] for n in names], dtype=torch.float64)
    N = len(b.f)
    for rnd in range(cfg.refine_rounds):
        if rnd > 0:
            body = model.build(shape, body.canonical_pose)
            rig = FitRig(model, body, names, cfg.shape_step, rig.vidx.numpy())
        base = torch.tensor([shape[n] for n in names], dtype=torch.float64)
        # optimise in metres of mean vertex motion (over the silhouette's vertices): parameters differ in effect by 100x
        sens = rig.jac[0][:, :len(rig.vidx) - b.face_vertices()].norm(dim=-1).mean(1).clamp(min=0.05) if names else torch.ones(0, dtype=torch.float64)
        z = torch.zeros(len(names), dtype=torch.float64, requires_grad=True)
        value = lambda: torch.minimum(torch.maximum(base + z / sens, lo), hi)  # noqa: E731

        def loss() -> torch.Tensor:
            v = value()
            total = _refine_loss(rig, b, sils, v - base if names else None, cfg)
            if held and names:
                total = total + N * ((rig.stature(v - base) - held) / STATURE_SCALE).square()
            return total + N * cfg.shape_prior * (v - prior_centre).square().sum()

        _adam([b.drot, b.trans, b.pose], cfg.lr * 0.5, cfg.refine_iters, loss, extra=([z], cfg.shape_lr))
        with torch.no_grad():
            shape.update({n: float(v) for n, v in zip(names, value())})
        log.info("refinement round %d: shape %s", rnd + 1, {n: round(shape[n], 3) for n in names})
        b.settle()
    if names:
        body = model.build(shape, body.canonical_pose)
        if held:
            body = hold_stature(model, body, held)
        rig = FitRig(model, body, [], cfg.shape_step, rig.vidx.numpy())
    return body, rig


def _refine_loss(rig: FitRig, b: _Batch, sils: Silhouettes, delta: torch.Tensor | None, cfg: FitConfig,
                 rows: torch.Tensor | None = None) -> torch.Tensor:
    """The photos' keypoint, pose and silhouette terms for a shape `delta` of the linearised body,
    summed over `rows` ((B,) bool; all of them by default)."""
    rows = torch.ones(len(b.f), dtype=torch.bool) if rows is None else rows
    j, v, G = rig.posed(b.pose, delta)
    R = b.rotation()
    per = _image_terms(rig, j, G, b, R, cfg) + _pose_terms(rig, b.pose, cfg)
    vpix = project(v, R, b.trans, b.f, b.wh)
    n_sil = vpix.shape[1] - b.face_vertices()
    sil = torch.stack([sils.loss(n, vpix[n, :n_sil], float(b.size2d[n]), cfg.silhouette_scale) if rows[n] else per.new_zeros(())
                       for n in range(len(b.f))])
    per = per + cfg.silhouette_weight * sil
    if n_sil < vpix.shape[1]:
        x = vpix[:, n_sil:, 0]
        ratio = (x.amax(1) - x.amin(1)).clamp(min=1.0) / b.face_w.clamp(min=1.0)
        per = per + cfg.face_box_weight * torch.log(ratio).square() * (b.face_w > 0)
    return per[rows].sum()


def _face_directions(photos: list[PhotoInput], f: torch.Tensor) -> torch.Tensor:
    """(N, 3) which way each photo's detected face points, in camera axes (focal lengths `f`
    (N,) px); zero where the pose stage found no face direction."""
    out = np.zeros((len(photos), 3))
    for n, p in enumerate(photos):
        if p.face_direction is not None and p.face_box is not None:
            x0, y0, x1, y1 = p.face_box
            out[n] = ray_frame_to_camera(p.face_direction, ((x0 + x1) / 2, (y0 + y1) / 2), float(f[n]), (p.width, p.height))
    return torch.tensor(out, dtype=torch.float64)


def _close_up_face_widths(photos: list[PhotoInput], cfg: FitConfig) -> torch.Tensor:
    """(N,) the detected face box's width in each face close-up (a face box and no keypoint below
    the shoulders), 0 elsewhere and with the term off. There the detector's neck, shoulders and
    ears are guesses 8-15 cm off that shrink the fitted head, while a face box is measured (on
    synth5 the true face spans 0.9-1.0 x its box's width in close-ups, the fitted one 0.56-0.75)."""
    return torch.tensor([p.face_box[2] - p.face_box[0] if cfg.face_box_weight and p.face_box is not None
                         and not (np.asarray(p.keypoints)[list(BELOW_SHOULDERS), 2] >= cfg.min_confidence).any() else 0.0
                         for p in photos], dtype=torch.float64)


def _report(rig: FitRig, photos: list[PhotoInput], b: _Batch, best: torch.Tensor, ruled: torch.Tensor, refit: dict[int, float],
            cfg: FitConfig) -> list[PhotoFit]:
    """Each photo's fitted pose, camera, keypoint error and facing hypothesis (and how many
    hypotheses its detected face ruled out, how far the fitted head turned from the direction
    that face points, and how far it was before a refit turned it, `refit`)."""
    with torch.no_grad():
        j, _, G = rig.posed(b.pose, with_vertices=False)
        R = b.rotation()
        err_px = (_detector_pixels(rig, j, G, b, R, cfg) - b.kp[..., :2]).norm(dim=-1)
    face_off = _face_off_deg(rig, b)
    fits = []
    for n, p in enumerate(photos):
        w = b.conf[n]
        e_px = float((err_px[n] * w).sum() / w.sum())
        cam = photo_camera(R[n], b.trans[n].detach(), float(b.f[n]), p.width, p.height)
        fits.append(PhotoFit(p.id, rig.to_pose(b.pose[n].detach().numpy()), cam, e_px / float(b.size2d[n]), e_px, int((w > 0).sum()),
                             facing={"hypothesis": int(best[n]) % cfg.yaw_starts, "mirrored": bool(best[n] >= cfg.yaw_starts),
                                     "face_seen": p.face_seen, **({"ruled_out": int(ruled[n])} if ruled[n] else {}),
                                     **({"face_direction_off_deg": round(float(face_off[n]), 1)}
                                        if face_off is not None and not bool(face_off[n].isnan()) else {}),
                                     **({"face_refit_from_deg": round(refit[n], 1)} if n in refit else {})}))
    return fits


def _judge(body: Body, photos: list[PhotoInput], fits: list[PhotoFit], close_up: torch.Tensor, cfg: FitConfig) -> None:
    """Score each fit against its mask and the other photos' colours; mark it used, or why not.
    A face close-up (`close_up` (N,) bool) is not judged by its keypoint error: it is fitted to
    its face box and mask instead of the neck, shoulders and ears the detector guessed."""
    disagreement = colour_disagreement(body, photos, [(fit.pose, fit.camera) for fit in fits], cfg.mask_resolution)
    typical = float(np.nanmedian(disagreement)) if np.isfinite(disagreement).any() else float("nan")
    for p, fit, d, cu in zip(photos, fits, disagreement, close_up.tolist()):
        if cu:
            fit.facing["close_up"] = True
        if np.isfinite(d) and typical > 0:
            fit.facing["colour_disagreement"] = round(float(d / typical), 3)
        if p.mask is not None:
            small, m = _mask_view(p, fit, cfg)
            fit.silhouette_iou = iou(silhouette(body, fit.pose, small), m)
        if fit.keypoint_error > cfg.max_error and not cu:
            fit.reason = f"keypoint fit error {fit.keypoint_error:.3f} > max_error {cfg.max_error}"
        elif fit.facing.get("colour_disagreement", 0.0) > cfg.max_colour_disagreement:
            fit.reason = (f"its colours disagree with the other photos' on the body ({fit.facing['colour_disagreement']:.2f} x the "
                          f"album's median > max_colour_disagreement {cfg.max_colour_disagreement}): a facing no hypothesis explains")
        elif p.mask is not None and fit.silhouette_iou < cfg.min_silhouette_iou:
            fit.reason = f"silhouette IoU {fit.silhouette_iou:.2f} < min_silhouette_iou {cfg.min_silhouette_iou}"
        fit.used = not fit.reason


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
