"""Reenactment: a video of a person drives the avatar.

Per frame: MediaPipe keypoints (`pfavatar.preprocess.pose`), then the album body fitter
(`pfavatar.body.fit`, all frames in one batch) with the subject's fitted shape held fixed, which
gives each frame a body pose and a camera (the fitter leaves the pelvis to the camera, so the
camera carries the body's place and heading in the video's view). Frames where nobody is found
hold the last pose (or the first found, at the start). Pose and camera parameters are then
smoothed in time with a One-Euro filter (Casiez et al. 2012; the ROMP / mmhuman3d settings), so
the avatar does not jitter, and the avatar is rendered with each frame's camera through
`pfavatar.avatar.posed`, the mapping the album term and animation use.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Annotated

import numpy as np
import torch
from annotated_types import Interval

from pfavatar.avatar.animation import Avatar, render_posed
from pfavatar.avatar.posed import PosedRenderConfig
from pfavatar.body import kinematics as kin
from pfavatar.body.camera import Camera
from pfavatar.body.album_fit import PhotoInput
from pfavatar.body.fit import FitConfig, fit_album
from pfavatar.body.model import Body, Pose
from pfavatar.config import Count, Fraction, NonNegative, Positive
from pfavatar.errors import InputError
from pfavatar.preprocess.pose import PoseConfig

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class OneEuroConfig:
    """One-Euro filter in frame units (cut-offs in cycles per frame)."""

    min_cutoff: Positive = 0.004  # cut-off at rest: lower = smoother when still
    beta: NonNegative = 0.7  # how fast the cut-off grows with speed: higher = less lag in fast motion
    d_cutoff: Positive = 1.0  # cut-off of the speed estimate


def one_euro(signal: np.ndarray, cfg: OneEuroConfig = OneEuroConfig()) -> np.ndarray:
    """Filter a (T, D) signal along T: each channel's cut-off follows its own smoothed speed."""
    def alpha(cutoff):
        tau = 1.0 / (2 * math.pi * cutoff)
        return 1.0 / (1.0 + tau)

    x = np.asarray(signal, np.float64)
    out = np.empty_like(x)
    out[0] = x[0]
    dx = np.zeros(x.shape[1:])
    a_d = alpha(cfg.d_cutoff)
    for t in range(1, len(x)):
        dx = a_d * (x[t] - out[t - 1]) + (1 - a_d) * dx
        a = alpha(cfg.min_cutoff + cfg.beta * np.abs(dx))
        out[t] = a * x[t] + (1 - a) * out[t - 1]
    return out


def jitter(points: np.ndarray) -> float:
    """Mean norm of the frame-to-frame acceleration (second difference) of (T, K, 3) points."""
    if len(points) < 3:
        return 0.0
    return float(np.linalg.norm(points[2:] - 2 * points[1:-1] + points[:-2], axis=-1).mean())


def hold_missing(items: list) -> list:
    """Frames where nothing was found (None) take the last found item (the first one at the start)."""
    found = [x for x in items if x is not None]
    if not found:
        raise InputError("reenactment: no person found in any frame of the video")
    last, out = found[0], []
    for x in items:
        last = x if x is not None else last
        out.append(last)
    return out


@dataclass(frozen=True)
class ReenactConfig:
    """reenact/<subject>/<video>: data/<subject>/videos/<video>.mp4|.mov|.webm drives the avatar."""

    size: Annotated[int, Interval(ge=16, le=2048)] = 512  # shorter side of the rendered avatar frames = the height (landscape) or width (portrait) of each side-by-side panel (px)
    max_frames: Count = 300  # frames read from the video (longer videos are cut)
    pose: PoseConfig = field(default_factory=lambda: PoseConfig(hands=False, min_keypoints=6))
    fit: FitConfig = field(default_factory=lambda: FitConfig(fit_shape=False, refine_rounds=0))
    smoothing: OneEuroConfig = field(default_factory=OneEuroConfig)
    posed: PosedRenderConfig = field(default_factory=PosedRenderConfig)
    background: tuple[Fraction, Fraction, Fraction] = (1.0, 1.0, 1.0)  # RGB of the avatar frames' background


def read_video(path, max_frames: int) -> tuple[list[np.ndarray], float]:
    """RGB uint8 frames and the frame rate of an mp4 / mov / webm (imageio-ffmpeg)."""
    import imageio.v2 as imageio

    try:
        reader = imageio.get_reader(str(path), format="FFMPEG")
        fps = float(reader.get_meta_data().get("fps") or 30.0)
        frames = []
        for frame in reader:
            frames.append(np.asarray(frame)[..., :3])
            if len(frames) >= max_frames:
                break
        reader.close()
    except (OSError, RuntimeError, ValueError) as exc:
        raise InputError(f"{path}: cannot read the video ({exc})") from None
    if not frames:
        raise InputError(f"{path}: the video has no frames")
    return frames, fps


def detect(frames: list[np.ndarray], cfg: PoseConfig) -> list[np.ndarray | None]:
    """OpenPose-18 keypoints (18, 3) per frame, None where nobody is found."""
    from pfavatar.preprocess.pose import Rejected, estimate_pose

    out = []
    for f in frames:
        try:
            out.append(np.asarray(estimate_pose(f, cfg)["body"], np.float64))
        except Rejected:
            out.append(None)
    return out


@dataclass
class Track:
    """Per-frame pose and camera, raw (fitted) and smoothed."""

    detected: list[bool]
    raw: list[tuple[Pose, Camera]]
    smooth: list[tuple[Pose, Camera]]


def _pack(pose: Pose, cam: Camera) -> np.ndarray:
    rot = kin.matrix_to_rotvec(cam.w2c[:3, :3].double()).numpy()
    return np.concatenate([pose.rotvecs.double().numpy().reshape(-1), pose.translation.double().numpy(), rot,
                           cam.w2c[:3, 3].double().numpy()])


def _unpack(v: np.ndarray, J: int, template: Camera) -> tuple[Pose, Camera]:
    pose = Pose(torch.as_tensor(v[: 3 * J].reshape(J, 3), dtype=torch.float32), torch.as_tensor(v[3 * J : 3 * J + 3], dtype=torch.float32))
    w2c = torch.eye(4)
    w2c[:3, :3] = kin.rotvec_to_matrix(torch.as_tensor(v[3 * J + 3 : 3 * J + 6])).float()
    w2c[:3, 3] = torch.as_tensor(v[3 * J + 6 :], dtype=torch.float32)
    return pose, Camera(K=template.K.clone(), w2c=w2c, width=template.width, height=template.height)


def track(body: Body, model, keypoints: list[np.ndarray | None], width: int, height: int, cfg: ReenactConfig) -> Track:
    """Fit every frame with a person (shape fixed to `body`'s), hold the others, smooth in time."""
    idx = [i for i, k in enumerate(keypoints) if k is not None]
    photos = [PhotoInput(f"frame_{i:05d}", keypoints[i], width, height, focal_px=float(max(width, height))) for i in idx]
    fit = fit_album(model, dict(body.shape), body.canonical_pose, photos, cfg.fit) if photos else None
    fitted: list = [None] * len(keypoints)
    for i, pf in zip(idx, fit.photos if fit else []):
        if pf.pose is not None:
            fitted[i] = (pf.pose, pf.camera)
    detected = [f is not None for f in fitted]
    raw = hold_missing(fitted)
    J = body.num_joints
    signal = np.stack([_pack(p, c) for p, c in raw])
    smooth = [_unpack(v, J, raw[0][1]) for v in one_euro(signal, cfg.smoothing)]
    log.info("tracked %d frames: %d with a person fitted", len(keypoints), sum(detected))
    return Track(detected, raw, smooth)


def camera_joints(body: Body, pose: Pose, cam: Camera) -> np.ndarray:
    """The body's OpenPose-18 keypoints in 3D camera coordinates, relative to the mid-hip (K, 3)."""
    kp, _ = body.keypoints(body.pose(pose))
    pts = (cam.w2c[:3, :3] @ kp.T).T + cam.w2c[:3, 3]
    pts = pts.double().numpy()
    return pts - 0.5 * (pts[8] + pts[11])


def accuracy(body: Body, track_: Track, truth_body: Body, truth: list[Pose], truth_cam: Camera) -> dict:
    """Joint error (mean, m; root-relative in the camera frame) and jitter, raw vs smoothed vs truth."""
    n = min(len(truth), len(track_.raw))
    gt = np.stack([camera_joints(truth_body, truth[i], truth_cam) for i in range(n)])
    out = {"frames": n, "truth_jitter": jitter(gt)}
    for key in ("raw", "smooth"):
        est = np.stack([camera_joints(body, *getattr(track_, key)[i]) for i in range(n)])
        out[f"{key}_joint_error"] = float(np.linalg.norm(est - gt, axis=-1).mean())
        out[f"{key}_jitter"] = jitter(est)
    return out


def render_track(avatar: Avatar, track_: Track, size: int, render_cfg, cfg: ReenactConfig) -> list[np.ndarray]:
    """The avatar in every frame's smoothed pose, seen by that frame's camera (shorter side `size`)."""
    from tqdm import tqdm

    frames = []
    for pose, cam in tqdm(track_.smooth, desc="reenact", mininterval=5):
        s = size / min(cam.width, cam.height)
        w, h = (max(2, round(cam.width * s / 2) * 2), max(2, round(cam.height * s / 2) * 2))
        frames.append(render_posed(avatar, pose, cam.resized(w, h), render_cfg, cfg.posed, cfg.background)["rgb"])
    return frames
