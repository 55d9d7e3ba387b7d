"""The album fit's facing decision: which of a photo's hypotheses (yaw start, keypoints as
detected or mirrored) the fit goes on with, and how far each fitted photo's colours are from
the others' (`pfavatar.body.facing` holds the colour consensus itself).

A front view with left and right swapped and a back view project to the same keypoints, and a
plain outfit looks alike from both sides, so neither keypoints nor colours can tell them apart.
A detected face can: a photo that shows the face is never fitted with the head turned away."""

from __future__ import annotations

import logging
from typing import Protocol

import cv2
import numpy as np
import torch

from pfavatar.body.camera import Camera
from pfavatar.body.facing import SurfaceColours, consensus_choice, surface_colours
from pfavatar.body.fit_rig import FIT_JOINTS, FitRig
from pfavatar.body.fit_terms import mask_size, photo_camera
from pfavatar.body.model import Body, Pose
from pfavatar.body.world import FRONT

log = logging.getLogger(__name__)


class ColouredPhoto(Protocol):
    id: str
    width: int
    height: int
    mask: np.ndarray | None
    image: np.ndarray | None


def photo_colours(body: Body, pose: Pose, camera: Camera, p: ColouredPhoto, resolution: int) -> SurfaceColours:
    """The photo's colours on the posed body, at the mask resolution."""
    W, H = mask_size(p.width, p.height, resolution)
    image = cv2.resize(np.asarray(p.image, np.float32), (W, H), interpolation=cv2.INTER_AREA)
    mask = cv2.resize(np.asarray(p.mask, np.float32), (W, H), interpolation=cv2.INTER_AREA) > 0.5
    with torch.no_grad():
        return surface_colours(body.pose(pose).vertices, body.faces, camera.resized(W, H), image, mask)


def coloured(photos: list[ColouredPhoto]) -> bool:
    """The colour consensus needs every photo's image and mask, and a few photos."""
    return len(photos) >= 3 and all(p.image is not None and p.mask is not None for p in photos)


def facing_angles(front: torch.Tensor, origin: torch.Tensor, R: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Degrees (B,) between a body part's front (B, 3), world axes, and the direction from its
    position `origin` (B, 3) or (3,) to each camera (world-to-camera R (B, 3, 3), t (B, 3))."""
    eye = -(R.transpose(1, 2) @ t[..., None])[..., 0]
    to_camera = torch.nn.functional.normalize(eye - origin.to(eye), dim=-1)
    return torch.rad2deg(torch.acos((to_camera * torch.nn.functional.normalize(front.to(eye), dim=-1)).sum(-1).clamp(-1, 1)))


def head_facing_angles(rig: FitRig, pose: torch.Tensor, R: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Degrees (B,) between each posed head's front and the direction to its camera: a detected
    face is the head's, which turns on the torso (pose parameters (B, P); the pelvis is not
    posed, its rotation is the camera's)."""
    slot = int(rig.fit_slots[FIT_JOINTS.index("head")])
    G = rig.joint_transforms(pose)[:, slot]
    head = rig.canonical(None)[1][slot]
    origin = (G[:, :3, :3] @ head.to(G)[:, None])[..., 0] + G[:, :3, 3]
    return facing_angles(G[:, :3, :3] @ torch.as_tensor(FRONT, dtype=G.dtype), origin, R, t)


def rule_out_facing_away(losses: torch.Tensor, angles: torch.Tensor, photos: list, max_deg: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Losses (N, H) with the hypotheses of `photos` that show a face (`face_seen`), whose head
    faces more than `max_deg` from the camera (angles (N, H)), set to infinity (never all of a
    photo's), and how many each photo lost (N,)."""
    away = torch.tensor([bool(p.face_seen) for p in photos], dtype=torch.bool)[:, None] & (angles > max_deg)
    away &= ~away.all(1, keepdim=True)
    for n in away.any(1).nonzero()[:, 0].tolist():
        log.info("photo %s shows a face: %d facing-away hypotheses ruled out", photos[n].id, int(away[n].sum()))
    return losses.masked_fill(away, float("inf")), away.sum(1)


def turn_deg(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Degrees of the rotation taking (3, 3) rotation `a` to each of (..., 3, 3) `b`, from the
    trace: exact at 180 degrees, where an axis-angle conversion loses the angle."""
    cos = ((a.transpose(-1, -2) @ b).diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2
    return torch.rad2deg(torch.acos(cos.clamp(-1, 1)))


def choose_facing(rig: FitRig, photos: list[ColouredPhoto], losses: torch.Tensor, R: torch.Tensor, t: torch.Tensor,
                  pose: torch.Tensor, f: torch.Tensor, starts: int, margin: float, unknown: float, resolution: int,
                  min_turn_deg: float) -> torch.Tensor:
    """Per photo, the hypothesis (N,) the fit goes on with, of losses (N, H): hypothesis h is yaw
    start h % `starts`, mirrored when h >= `starts`. The keypoint loss's best, unless hypotheses
    within `margin` of it, turned at least `min_turn_deg` from it, paint colours that clearly agree
    better with the other photos'. The detector's own left and right are trusted unless swapping
    them fits the keypoints better by that margin, or the colours say so.

    Colours are asked only about a turned body (a depth flip: front for back, left for right),
    which keypoints cannot see. A body turned less is judged by the keypoints' foreshortening,
    while a checked or striped outfit paints nearly as well a quarter turn off."""
    S = starts
    best = losses[:, :S].argmin(1)
    if losses.shape[1] > S:
        swapped_fits = losses[:, S:].amin(1) * (1 + margin) < losses[:, :S].amin(1)
        best = torch.where(swapped_fits, S + losses[:, S:].argmin(1), best)
    if not coloured(photos):
        return best
    candidates, index = [], []
    for n, p in enumerate(photos):
        close = ((losses[n] <= losses[n, best[n]] * (1 + margin) + 1e-6)
                 & (turn_deg(R[n, best[n]], R[n]) >= min_turn_deg)).nonzero()[:, 0].tolist()
        order = [int(best[n])] + [h for h in close if h != int(best[n])]
        index.append(order)
        candidates.append([photo_colours(rig.body, rig.to_pose(pose[n, h].numpy()),
                                         photo_camera(R[n, h], t[n, h], float(f[n]), p.width, p.height), p, resolution)
                           for h in order])
    picks, _ = consensus_choice(candidates, unknown=unknown)
    for n, k in enumerate(picks):
        if k:
            log.info("photo %s: facing hypothesis %d%s chosen by colour over the keypoints' %d", photos[n].id,
                     index[n][k] % S, " (left/right swapped)" * (index[n][k] >= S), int(best[n]) % S)
    return torch.tensor([index[n][k] for n, k in enumerate(picks)])


def colour_disagreement(body: Body, photos: list[ColouredPhoto], placements: list[tuple[Pose, Camera]], resolution: int) -> np.ndarray:
    """Each fitted photo's colour disagreement with the others' on the shared surface (NaN where unknown)."""
    if not coloured(photos):
        return np.full(len(placements), np.nan)
    colours = [[photo_colours(body, pose, cam, p, resolution)] for p, (pose, cam) in zip(photos, placements)]
    return np.array(consensus_choice(colours)[1])
