"""Which way a photo's body faces, decided by the album's colours, not only by its keypoints.

2D keypoints leave the facing ambiguous: a body seen from the back with its left and right
swapped (what keypoint detectors, trained mostly on front views, often report) projects like a
body seen from the front, and profile views flip the same way. The keypoint loss cannot tell
these hypotheses apart, but the photos can: each hypothesis paints the photo's pixels onto a
different side of the shared body (a face where the back of the head should be), and the other
photos, most of them fitted right, have already painted that surface. `surface_colours` lifts a
photo's colours onto the body's vertices through a hypothesis; `consensus_choice` picks, per
photo, the hypothesis whose colours agree best with the other photos' (a per-vertex median,
robust to the few photos that are wrong themselves), and scores every chosen fit against that
consensus so a photo that agrees with none of its hypotheses can be dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from pfavatar.body.camera import Camera
from pfavatar.body.raster import rasterize
from pfavatar.pose.openpose import FLIP_PERMUTATION


def mirrored(keypoints: np.ndarray | torch.Tensor):
    """OpenPose-18 keypoints (..., 18, C) with left and right swapped."""
    return keypoints[..., list(FLIP_PERMUTATION), :]


@dataclass
class SurfaceColours:
    """A photo's colours on the body's vertices (V, 3), divided by the photo's median brightness
    (lighting differs between photos), and which vertices the photo sees (V,)."""

    colours: np.ndarray
    seen: np.ndarray


def surface_colours(vertices: torch.Tensor, faces: torch.Tensor, camera: Camera, image: np.ndarray,
                    mask: np.ndarray) -> SurfaceColours:
    """Lift an (H, W, 3) image's person pixels (`mask` (H, W) bool, the camera at (W, H)) onto the
    visible vertices of the posed mesh: each pixel's colour goes to its triangle's three
    vertices, weighted by its barycentrics."""
    frags = rasterize(camera, vertices, faces)
    face = frags.face.numpy().reshape(-1)
    hit = (face >= 0) & mask.reshape(-1)
    tri = faces.numpy()[face[hit]]  # (P, 3)
    w = frags.bary.numpy().reshape(-1, 3)[hit]
    rgb = image.reshape(-1, 3)[hit]
    V = len(vertices)
    total = np.zeros((V, 3))
    weight = np.zeros(V)
    for k in range(3):
        np.add.at(total, tri[:, k], w[:, k:k + 1] * rgb)
        np.add.at(weight, tri[:, k], w[:, k])
    seen = weight > 0.5
    colours = np.where(seen[:, None], total / np.maximum(weight, 1e-9)[:, None], 0.0)
    if seen.any():  # one gain per photo (its brightness), never per channel: the hue is the evidence
        colours = colours / max(float(np.median(colours[seen].mean(1))), 1e-3)
    return SurfaceColours(colours.astype(np.float32), seen)


def disagreement(c: SurfaceColours, consensus: np.ndarray, valid: np.ndarray, min_overlap: int) -> float:
    """Mean absolute colour difference on the vertices both see; NaN with too little overlap."""
    both = c.seen & valid
    if both.sum() < min_overlap:
        return float("nan")
    return float(np.abs(c.colours[both] - consensus[both]).mean())


def _consensus(chosen: list[SurfaceColours], min_views: int) -> tuple[np.ndarray, np.ndarray]:
    stack = np.stack([np.where(c.seen[:, None], c.colours, np.nan) for c in chosen]) if chosen else np.zeros((0, 0, 3))
    count = np.sum([c.seen for c in chosen], axis=0) if chosen else np.zeros(0)
    valid = count >= min_views
    med = np.zeros(stack.shape[1:], np.float32)
    if valid.any():
        med[valid] = np.nanmedian(stack[:, valid], axis=0)
    return med, valid


def consensus_choice(candidates: list[list[SurfaceColours]], unknown: float = 2.0, switch: float = 0.7, rounds: int = 2,
                     min_views: int = 2, min_overlap: int = 200) -> tuple[list[int], list[float]]:
    """Per photo, the index of the candidate (hypothesis) whose colours agree best with the
    other photos' chosen ones; candidates[n][0] is the keypoint fit's own choice, replaced only
    by a candidate whose disagreement is below `switch` x its own (a plain outfit looks alike
    from the front and the back: there the colours must not decide on noise).
    A candidate that paints surface no other photo sees has no evidence for or against it: it
    scores `unknown` x the album's typical (median) disagreement, so it replaces only a pick
    that disagrees that much (a back view's wrong hypothesis, painting a back onto the front
    the other photos saw), never a pick that agrees as photos usually do.
    Returns the picks and each pick's disagreement (NaN: too little overlap to tell)."""
    pick = [0] * len(candidates)

    def scores_of(n: int, cands: list[SurfaceColours]) -> np.ndarray:
        consensus, valid = _consensus([candidates[m][pick[m]] for m in range(len(candidates)) if m != n], min_views)
        return np.array([disagreement(c, consensus, valid, min_overlap) for c in cands])

    for _ in range(rounds):
        current = np.array([scores_of(n, [cands[pick[n]]])[0] for n, cands in enumerate(candidates)])
        typical = float(np.nanmedian(current)) if np.isfinite(current).any() else 0.0
        changed = False
        for n, cands in enumerate(candidates):
            if len(cands) < 2:
                continue
            scores = np.nan_to_num(scores_of(n, cands), nan=unknown * typical)
            best = int(np.argmin(scores))
            if scores[best] < switch * scores[pick[n]]:
                changed, pick[n] = True, best
        if not changed:
            break
    return pick, [float(scores_of(n, [candidates[n][pick[n]]])[0]) for n in range(len(candidates))]
