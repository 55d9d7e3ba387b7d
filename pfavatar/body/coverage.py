"""Which parts of the body the album's usable photos saw, and which the avatar must invent.

A body surface triangle counts as observed when, in at least one used photo, the fitted posed
body shows it at a pixel inside the person mask (depth-tested rasterization: the front hides the
back; occluders are outside the mask). Shares are of canonical surface area, per body region
(head, upper body, legs, feet, hands) and per side (front, back, sides: the canonical normal's
direction; the body faces +Z). A region or side observed below `min_share` is reported as
invented, so a user knows which photos to add.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch

from pfavatar.body.album_fit import AlbumFit
from pfavatar.body.model import PARTS, Body
from pfavatar.body.raster import rasterize

REGIONS = ("head", "upper body", "hands", "legs", "feet")
SIDES = ("front", "back", "sides")
MAX_SIDE = 256  # photos are rasterized at most this large: coverage needs no more


def triangle_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) the area of each triangle of `vertices` (V, 3) indexed by `faces` (F, 3)."""
    v = np.asarray(vertices, np.float64)[faces]
    return 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)


def _face_geometry(body: Body) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per canonical triangle: area, region index, side index."""
    v = body.vertices.numpy().astype(np.float64)
    f = body.faces.numpy()
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    normal = cross / np.maximum(2 * area[:, None], 1e-12)
    label = np.asarray(PARTS)[body.part_labels.numpy()[f[:, 0]]]
    hip_y = float(body.joints[[body.joint_index("l_hip"), body.joint_index("r_hip")], 1].mean())
    below_hip = v[f].mean(axis=1)[:, 1] < hip_y
    region = np.select(
        [label == "head", np.char.endswith(label.astype(str), "_hand"), np.char.endswith(label.astype(str), "_foot"), below_hip],
        [0, 2, 4, 3], default=1,
    )
    side = np.where(normal[:, 2] > 0.5, 0, np.where(normal[:, 2] < -0.5, 1, 2))
    return area, region, side


def photo_faces(fit: AlbumFit, masks: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """{photo id: (F,) bool} the canonical triangles each used photo shows inside its person mask."""
    body = fit.body
    out = {}
    for photo in fit.photos:
        if not photo.used or photo.pose is None or photo.id not in masks:
            continue
        cam = photo.camera
        scale = min(1.0, MAX_SIDE / max(cam.width, cam.height))
        cam = cam.resized(max(1, round(cam.width * scale)), max(1, round(cam.height * scale)))
        with torch.no_grad():
            frags = rasterize(cam, body.pose(photo.pose).vertices, body.faces)
        mask = cv2.resize(masks[photo.id].astype(np.float32), (cam.width, cam.height), interpolation=cv2.INTER_AREA) > 0.5
        face = frags.face.numpy()
        seen = np.zeros(len(body.faces), bool)
        seen[np.unique(face[(face >= 0) & mask])] = True
        out[photo.id] = seen
    return out


def observed_faces(fit: AlbumFit, masks: dict[str, np.ndarray]) -> np.ndarray:
    """(F,) bool: canonical triangles some used photo shows inside its person mask."""
    seen = np.zeros(len(fit.body.faces), bool)
    for faces in photo_faces(fit, masks).values():
        seen |= faces
    return seen


def redundant_photos(fit: AlbumFit, masks: dict[str, np.ndarray], k: int, keep: int = 2) -> list[str]:
    """`k` used photos whose surface the other photos see best, chosen greedily (sorted by id):
    each in turn is the photo whose absence leaves the least surface area seen by no photo.
    Holding these out scores the avatar on views it could have learned, without taking away
    the only photo of the back. At least `keep` photos are left. A face close-up (the fit's
    `facing.close_up`) is held out only when no other photo can be: its fit rests on the neck
    and shoulders the detector guessed, and the head it shows is what every photo sees, so
    scoring it would measure its own fit more than the avatar."""
    area, _, _ = _face_geometry(fit.body)
    faces = photo_faces(fit, masks)
    close_ups = {p.id for p in fit.photos if p.facing.get("close_up")}
    left = sorted(faces)
    count = np.sum([faces[i] for i in left], axis=0) if left else np.zeros(len(area))
    chosen = []
    while len(chosen) < k and len(left) > keep:
        pool = [i for i in left if i not in close_ups] or left
        lost = [float(area[faces[i] & (count == 1)].sum()) for i in pool]
        pick = pool[int(np.argmin(lost))]  # argmin takes the first of ties: the smallest id
        chosen.append(pick)
        left.remove(pick)
        count = count - faces[pick]
    return sorted(chosen)


def album_coverage(fit: AlbumFit, masks: dict[str, np.ndarray], min_share: float = 0.3) -> dict:
    """Observed share of each region and side, and the ones the avatar had to invent."""
    area, region, side = _face_geometry(fit.body)
    seen = observed_faces(fit, masks)

    def share(sel: np.ndarray) -> float:
        total = area[sel].sum()
        return round(float(area[sel & seen].sum() / total), 3) if total > 0 else 0.0

    regions = {name: share(region == i) for i, name in enumerate(REGIONS)}
    sides = {name: share(side == i) for i, name in enumerate(SIDES)}
    invented = [k for k, v in {**sides, **regions}.items() if v < min_share]
    return {
        "photos_used": sum(p.used for p in fit.photos),
        "observed": share(np.ones_like(seen)),
        "regions": regions,
        "sides": sides,
        "min_share": min_share,
        "invented": invented,
    }


def coverage_lines(cov: dict) -> list[str]:
    """Two short lines for logs and the summary page."""
    shares = ", ".join(f"{k} {v:.0%}" for k, v in {**cov["sides"], **cov["regions"]}.items())
    invented = ", ".join(cov["invented"]) if cov["invented"] else "none"
    return [
        f"album coverage: {cov['observed']:.0%} of the body surface seen in {cov['photos_used']} photos ({shares})",
        f"invented by the avatar (seen below {cov['min_share']:.0%}; add photos of them): {invented}",
    ]
