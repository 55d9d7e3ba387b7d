"""Fit a body pose and a camera to a photo's OpenPose-18 keypoints.

The body is given as a differentiable function `joints_fn(pose (B, P)) -> (B, 18, 3)`: world
keypoints of the body model posed by `pose` (zeros = the canonical A-pose). The camera has a
fixed field of view (phone photos: unknown focal length trades off against distance, and a
prior FOV is the stable choice) and an extrinsic rotation + translation that are fitted. The
facing direction is ambiguous from 2D alone, so several yaw starts are optimized in one batch
(with all photos together) and the best is kept. Loss: confidence-weighted robust reprojection
error in units of the person's 2D size, plus a pose prior towards the canonical pose.

The reported error (mean keypoint distance / person height in the image) decides whether a
photo is good enough for the photometric term.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

from pfavatar.body.camera import Camera, look_at, orbit_eye


@dataclass(frozen=True)
class FitConfig:
    """Per-photo body pose and camera fitting."""

    fov_deg: float = 50.0  # assumed vertical field of view of the photos (degrees)
    yaw_starts: int = 4  # facing directions tried per photo (evenly spaced)
    global_iters: int = 60  # Adam iterations on the camera only
    pose_iters: int = 150  # then on camera + body pose
    lr: float = 0.03  # Adam learning rate
    pose_prior: float = 0.02  # weight of the squared pose-parameter prior
    robust_scale: float = 0.3  # Geman-McClure scale of keypoint residuals, in units of the person's 2D size
    min_confidence: float = 0.3  # keypoints below this confidence are ignored
    min_keypoints: int = 6  # photos with fewer usable keypoints are not fitted
    max_error: float = 0.05  # photos whose mean keypoint error exceeds this fraction of the person's height are dropped


@dataclass
class PhotoFit:
    pose: np.ndarray  # (P,) body pose parameters
    camera: Camera  # fitted camera at the photo's resolution
    error: float  # mean keypoint error / person height in the image
    error_px: float  # mean keypoint error in pixels
    keypoints_used: int
    ok: bool  # error within max_error


def _rodrigues(v: torch.Tensor) -> torch.Tensor:
    """Axis-angle (B, 3) -> rotation matrices (B, 3, 3), differentiable near zero."""
    theta = v.norm(dim=-1, keepdim=True).clamp(min=1e-8)
    k = v / theta
    K = torch.zeros(v.shape[0], 3, 3, dtype=v.dtype)
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 0] = -k[:, 2], k[:, 1], k[:, 2]
    K[:, 1, 2], K[:, 2, 0], K[:, 2, 1] = -k[:, 0], -k[:, 1], k[:, 0]
    s, c = torch.sin(theta)[..., None], torch.cos(theta)[..., None]
    return torch.eye(3, dtype=v.dtype) + s * K + (1 - c) * (K @ K)


def fit_photos(
    keypoints: list[np.ndarray],
    sizes: list[tuple[int, int]],
    joints_fn: Callable[[torch.Tensor], torch.Tensor],
    pose_dim: int,
    cfg: FitConfig,
) -> list[PhotoFit | None]:
    """Fit every photo (keypoints (18,3) pixels+confidence, size (width, height)); None where unusable."""
    usable = []
    for i, kp in enumerate(keypoints):
        if int((np.asarray(kp)[:, 2] >= cfg.min_confidence).sum()) >= cfg.min_keypoints:
            usable.append(i)
    out: list[PhotoFit | None] = [None] * len(keypoints)
    if not usable:
        return out
    with torch.no_grad():
        canon = joints_fn(torch.zeros(1, pose_dim))[0].double()  # (18, 3)
    centre = canon.mean(0).numpy()
    S = cfg.yaw_starts
    B = len(usable) * S
    kp = torch.tensor(np.stack([keypoints[i] for i in usable]), dtype=torch.float64).repeat_interleave(S, 0)
    conf = torch.where(kp[..., 2] >= cfg.min_confidence, kp[..., 2], torch.zeros_like(kp[..., 2]))
    wh = torch.tensor([sizes[i] for i in usable], dtype=torch.float64).repeat_interleave(S, 0)
    f = 0.5 * wh[:, 1] / math.tan(math.radians(cfg.fov_deg) / 2)
    # Initial extrinsics: camera at each yaw, distance from the 2D vs 3D extent of the visible joints.
    rot0, trans0, scale2d = [], [], []
    for b in range(B):
        vis = conf[b] > 0
        pts2, pts3 = kp[b, vis, :2], canon[vis]
        ext2 = float((pts2.max(0).values - pts2.min(0).values).norm())
        ext3 = float((pts3.max(0).values - pts3.min(0).values).norm())
        dist = float(f[b]) * ext3 / max(ext2, 1.0)
        az = 360.0 * (b % S) / S
        w2c = look_at(orbit_eye(az, 0.0, dist, centre), centre)
        # shift so the visible joints' centroid lands on their 2D centroid
        c2 = pts2.mean(0).numpy()
        cx, cy = float(wh[b, 0]) / 2, float(wh[b, 1]) / 2
        w2c[0, 3] += (c2[0] - cx) * dist / float(f[b])
        w2c[1, 3] += (c2[1] - cy) * dist / float(f[b])
        rot0.append(w2c[:3, :3])
        trans0.append(w2c[:3, 3])
        scale2d.append(max(float(pts2[:, 1].max() - pts2[:, 1].min()), ext2 * 0.5, 1.0))
    rot0 = torch.tensor(np.stack(rot0))
    trans = torch.tensor(np.stack(trans0), requires_grad=True)
    drot = torch.zeros(B, 3, dtype=torch.float64, requires_grad=True)
    # not exactly 0: pfavatar.body.kinematics.rotvec_to_matrix has a zero gradient at the zero rotation
    pose = torch.full((B, pose_dim), 1e-4, requires_grad=True)
    scale2d = torch.tensor(scale2d, dtype=torch.float64)
    cxy = wh / 2

    def residual():
        joints = joints_fn(pose).double()  # (B, 18, 3)
        R = _rodrigues(drot) @ rot0
        cam = joints @ R.transpose(1, 2) + trans[:, None]
        z = cam[..., 2].clamp(min=1e-3)
        pix = cam[..., :2] / z[..., None] * f[:, None, None] + cxy[:, None]
        return (pix - kp[..., :2]).norm(dim=-1)  # (B, 18) pixels

    def loss_fn(with_pose: bool):
        r = residual() / scale2d[:, None]
        s2 = cfg.robust_scale**2
        robust = (r.square() / (r.square() + s2)) * s2  # Geman-McClure in units of the body's 2D size
        per = (conf * robust).sum(1) / conf.sum(1).clamp(min=1e-6)
        if with_pose:
            per = per + cfg.pose_prior * 1e-2 * pose.double().square().sum(1)
        return per

    for params, iters, with_pose in (([drot, trans], cfg.global_iters, False), ([drot, trans, pose], cfg.pose_iters, True)):
        opt = torch.optim.Adam(params, lr=cfg.lr)
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, max(1, iters), eta_min=0.02 * cfg.lr)  # no Adam jitter floor
        for _ in range(iters):
            opt.zero_grad()
            loss_fn(with_pose).sum().backward()
            opt.step()
            sched.step()
    with torch.no_grad():
        final = loss_fn(True).view(len(usable), S)
        err_px = residual()
        R = _rodrigues(drot) @ rot0
    best = final.argmin(1)
    for n, i in enumerate(usable):
        b = n * S + int(best[n])
        w = conf[b]
        e_px = float((err_px[b] * w).sum() / w.sum())
        rel = e_px / float(scale2d[b])
        w2c = np.eye(4)
        w2c[:3, :3] = R[b].numpy()
        w2c[:3, 3] = trans[b].detach().numpy()
        cam = Camera.from_fov(cfg.fov_deg, int(wh[b, 0]), int(wh[b, 1]), w2c)
        out[i] = PhotoFit(pose=pose[b].detach().numpy().copy(), camera=cam, error=rel, error_px=e_px,
                          keypoints_used=int((w > 0).sum()), ok=rel <= cfg.max_error)
    return out


# Joints whose rotations are fitted (semantic names, see pfavatar.body.model.SEMANTIC_JOINTS).
# The pelvis is left out: its rotation is the camera's.
FIT_JOINTS = (
    "spine1", "spine2", "spine3", "neck", "head", "l_collar", "l_shoulder", "l_elbow", "l_wrist",
    "r_collar", "r_shoulder", "r_elbow", "r_wrist", "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle",
)


def body_keypoints_fn(body, joint_names: tuple[str, ...] = FIT_JOINTS):
    """(joints_fn, pose_dim, to_pose) for a `pfavatar.body.model.Body`.

    The mesh regressor uses thousands of vertices per keypoint; posing them all at every
    iteration of a batched fit is slow on CPU. Each keypoint is instead skinned as one point,
    with the joint weights its regressor aggregates (sum_v c_kv w_vj, plus its direct joint
    terms): exact for rigid neighbourhoods, within millimetres elsewhere (checked in tests).
    `to_pose(vector)` gives the body's `Pose` for a fitted vector.
    """
    from pfavatar.body import kinematics as kin
    from pfavatar.body.model import NUM_BODY_KP, Pose

    fit_idx = [body.joint_index(n) for n in joint_names]
    J = body.num_joints
    kpv, kpj = body.kp_vertex[:NUM_BODY_KP], body.kp_joint[:NUM_BODY_KP]
    dense_w = torch.zeros(body.vertices.shape[0], J).scatter_add_(1, body.skin_indices, body.skin_weights)
    A = kpv @ dense_w + kpj  # (18, J) aggregated skinning weights
    A = A / A.sum(1, keepdim=True).clamp(min=1e-8)
    canon = kpv @ body.vertices + kpj @ body.joints  # (18, 3)
    # Only the joints that move a keypoint (and their ancestors) enter the kinematic chain.
    keep: set[int] = set(fit_idx)
    for j in torch.nonzero(A.abs().sum(0) > 1e-6)[:, 0].tolist():
        while j >= 0 and j not in keep:
            keep.add(j)
            j = body.parents[j]
    for j in list(keep):
        while body.parents[j] >= 0:
            j = body.parents[j]
            keep.add(j)
    sub = sorted(keep)
    remap = {j: i for i, j in enumerate(sub)}
    sub_parents = [remap[body.parents[j]] if body.parents[j] >= 0 else -1 for j in sub]
    sub_heads = body.joints[sub]
    sub_A = A[:, sub]
    sub_fit = torch.tensor([remap[j] for j in fit_idx])
    idx = torch.tensor(fit_idx)

    def joints_fn(p: torch.Tensor) -> torch.Tensor:
        rot = torch.zeros(p.shape[0], len(sub), 3, dtype=p.dtype).index_copy(1, sub_fit, p.view(p.shape[0], -1, 3))
        G = kin.forward_kinematics(rot, torch.zeros(p.shape[0], 3, dtype=p.dtype), sub_heads.to(p.dtype), sub_parents)
        T = torch.einsum("kj,bjmn->bkmn", sub_A.to(p.dtype), G)  # (B, 18, 4, 4)
        return kin.apply_transforms(T, canon.to(p.dtype))

    def rotvecs(p: torch.Tensor) -> torch.Tensor:
        rot = torch.zeros(p.shape[0], J, 3, dtype=p.dtype)
        return rot.index_copy(1, idx, p.view(p.shape[0], len(idx), 3))

    def to_pose(vector: np.ndarray) -> "Pose":
        return Pose(rotvecs(torch.as_tensor(vector, dtype=torch.float32)[None])[0], torch.zeros(3))

    return joints_fn, 3 * len(joint_names), to_pose
