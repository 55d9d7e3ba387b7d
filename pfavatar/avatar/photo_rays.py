"""The album's own pixels as supervision: photo rays mapped into canonical space, on demand.

For a photo whose body pose and camera are fitted (`pfavatar.body.fit`), `PhotoSource` keeps
only per-pixel maps at the photo's working resolution: the colour, a label (person /
background near the body / unknown) and the depth interval where the pixel's ray passes within
`max_distance` of the posed body (from the projected posed vertices' depths, spread by a
min/max filter as wide as `max_distance` in pixels). A training step draws a few pixels and
`PhotoSource.rays` samples their rays in that interval and carries each sample back to the
canonical A-pose with `pfavatar.body.posed_space` (inverse skinning from the nearest point of
the posed surface, the mapping animation and reenactment render with). The
canonical field is then queried there and composited along the posed ray, so a photo in any
pose supervises the one canonical avatar. Memory grows with pixels (a few MB per photo),
never with pixels x samples, and a step costs the same for any album size.

Labels: person (mask); background (outside the mask, inside the band around the body where
rays pass near it: they teach emptiness); unknown (outside the mask but inside the fitted
body's dilated silhouette: an occluder or a fit error) is never sampled, so occluders in front
of the person never carve holes in the avatar. Samples farther than `max_distance` from the
posed body are empty; where body parts touch in the pose (hand on hip) the nearest posed
surface can belong to the wrong part, and a sample whose canonical point does not skin back
within `round_trip_tolerance` is dropped.

Person pixels where the fitted body is the front-most surface also map exactly (rasterized
barycentrics, no nearest-vertex step) to a canonical surface point: the album's colour at that
point, a direct and cheap supervision of the field's colour at the surface.

Colour where two limbs of the fitted body meet in the photo (an arm beside or over the trunk,
one thigh over the other) is not trusted: there a few centimetres of pose or camera error hand
a pixel to the wrong limb (a sleeve's stripes painted on the hip). Person pixels within
`edge_margin` of such a seam still teach the silhouette, but no colour.

The fit places each photo a centimetre or two off, so a pattern finer than that (stripes,
checks) lands out of phase from photo to photo and view to view: the colour to expect at a
point is the photo's colour averaged over that error. `blur` averages each photo's person
pixels over a Gaussian of that radius at the body's depth before they teach.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch
from pfavatar.body.camera import Camera
from pfavatar.body.posed_space import PosedSpace
from pfavatar.body.raster import interpolate, rasterize, vertex_normals

PERSON, BACKGROUND, UNKNOWN = 1, 0, -1
KEEP_MARGIN = 0.03  # a photo's kept faces reach this far beyond their fitted silhouette (x the image height): fit error, hair


@dataclass
class RayBatch:
    """Canonical sample points of a batch of photo rays."""

    points: torch.Tensor  # (R, S, 3) canonical positions
    valid: torch.Tensor  # (R, S) bool: near the posed body and round-trip consistent
    deltas: torch.Tensor  # (R, S) posed-space distance between samples (m)
    rgb: torch.Tensor  # (R, 3) target colour
    label: torch.Tensor  # (R,) PERSON or BACKGROUND
    posed: torch.Tensor  # (R, S, 3) the samples' posed-space positions
    trusted: torch.Tensor  # (R,) bool: the pixel's colour may teach the field's (away from the fitted body's seams)
    normal: torch.Tensor  # (R, 3) the fitted body's normal the pixel shows, in camera axes, turned to the camera (0 off the body)


@dataclass
class SurfaceSample:
    """Surface points a photo's person pixels show exactly."""

    canonical: torch.Tensor  # (N, 3) canonical positions
    rgb: torch.Tensor  # (N, 3) the photo's colour there
    posed: torch.Tensor  # (N, 3) their fitted-pose positions
    face: np.ndarray  # (N,) the posed triangle each lies on
    bary: np.ndarray  # (N, 3) and its barycentrics
    normal: torch.Tensor  # (N, 3) the fitted body's normal there, in camera axes, turned to the camera


class PhotoSource:
    """One fitted photo's pixel maps and posed body, ready to sample rays from."""

    def __init__(self, image: np.ndarray, mask: np.ndarray, camera: Camera, space: PosedSpace, dilate_px: int,
                 edge_margin: float = 0.0, face_limbs: np.ndarray | None = None, keep_faces: np.ndarray | None = None,
                 blur: float = 0.0):
        """image HxWx3 in [0,1], mask HxW in [0,1] and camera all at the working resolution;
        `space`: the fitted posed body (its cut-off is the rays' `max_distance`). Person pixels
        where the fitted body is the front-most surface also get their exact canonical surface
        point (`surface_points`); those within `edge_margin` (m, at the body's depth) of a seam
        between two limbs (`face_limbs`: each face's limb, `limb_labels`) or a depth step of the
        fitted body are not `trusted` for colour and have none. With `keep_faces` (bool per face),
        person pixels farther than `KEEP_MARGIN` of the image height from those faces' silhouette
        are "unknown": the photo teaches nothing there. `blur` (m at the body's depth) is the
        Gaussian radius the person's colours are averaged over first (`blur_in_mask`)."""
        H, W = mask.shape
        max_distance = space.max_distance
        self.camera, self.space = camera, space
        self.posed = space.posed_vertices
        pix, depth = camera.project(self.posed)
        inside = (depth > 1e-3) & (pix[:, 0] >= 0) & (pix[:, 1] >= 0) & (pix[:, 0] < W) & (pix[:, 1] < H)
        x, y = pix[inside, 0].astype(int), pix[inside, 1].astype(int)
        front = np.full((H, W), 1e9, np.float32)  # finite sentinels: OpenCV's min/max filters mishandle inf
        back = np.full((H, W), -1e9, np.float32)
        np.minimum.at(front, (y, x), depth[inside].astype(np.float32))
        np.maximum.at(back, (y, x), depth[inside].astype(np.float32))
        f = float(camera.K[1, 1])
        z = float(np.median(depth[inside])) if inside.any() else 1.0
        if blur > 0:
            image = blur_in_mask(image, mask > 0.5, blur * f / max(z, 1e-3))
        self.image = torch.as_tensor((np.clip(image, 0, 1) * 255 + 0.5).astype(np.uint8).reshape(-1, 3))
        r = int(np.ceil(max_distance * f / max(z, 1e-3))) + 1  # max_distance in pixels, at the body's depth
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        front = cv2.erode(front, disc)  # min filter: the nearest surface within r pixels
        back = cv2.dilate(back, disc)
        band = (front < 1e8) & (back > -1e8)
        self.near = np.where(band, np.maximum(front - max_distance, 1e-3), 0).astype(np.float32).reshape(-1)
        self.far = np.where(band, back + max_distance, 0).astype(np.float32).reshape(-1)
        # the fitted body's own silhouette: splatted vertices closed over their spacing
        hit = np.zeros((H, W), np.uint8)
        hit[y, x] = 1
        k = max(1, int(np.ceil(0.015 * f / max(z, 1e-3))))
        sil = cv2.morphologyEx(hit, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * k + 1, 2 * k + 1)))
        near_body = cv2.dilate(sil, np.ones((2 * dilate_px + 1, 2 * dilate_px + 1), np.uint8)) > 0
        person = mask > 0.5
        label = np.where(person, PERSON, np.where(near_body, UNKNOWN, BACKGROUND))
        faces = space.faces
        frags = rasterize(camera, torch.as_tensor(self.posed, dtype=torch.float32), torch.as_tensor(faces))
        if keep_faces is not None:
            face_map = frags.face.numpy()
            kept = ((face_map >= 0) & keep_faces[np.maximum(face_map, 0)]).astype(np.uint8)
            m = max(1, round(KEEP_MARGIN * H))
            kept = cv2.dilate(kept, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * m + 1, 2 * m + 1))) > 0
            label = np.where(person & ~kept, UNKNOWN, label)
            person &= kept  # the part of the mask this photo teaches
        self.label = label.reshape(-1).astype(np.int8)
        flat_band = band.reshape(-1)
        self.person_idx = np.flatnonzero((self.label == PERSON) & flat_band).astype(np.int32)
        self.background_idx = np.flatnonzero((self.label == BACKGROUND) & flat_band).astype(np.int32)
        self.mask_coverage = float(len(self.person_idx) / max(1, int(person.sum())))  # mask pixels the body reaches
        self.silhouette = sil > 0
        limbs = np.zeros(len(faces), np.int64) if face_limbs is None else face_limbs
        radius = int(np.ceil(edge_margin * f / max(z, 1e-3))) if edge_margin > 0 else -1
        self.trusted = ~seams(frags.face.numpy(), frags.depth.numpy(), limbs, radius).reshape(-1)
        hit = (frags.face.numpy().reshape(-1) >= 0) & (self.label == PERSON) & self.trusted
        self.surface_face = frags.face.numpy().reshape(-1)[hit].astype(np.int32)  # the posed triangle each one lies on
        self.surface_bary = frags.bary.numpy().reshape(-1, 3)[hit].astype(np.float32)
        tri, bary = faces[self.surface_face], self.surface_bary
        cv = space.canonical_vertices.astype(np.float32)
        self.surface_points = np.einsum("nk,nkc->nc", bary, cv[tri]).astype(np.float32)
        self.surface_posed = np.einsum("nk,nkc->nc", bary, self.posed[tri]).astype(np.float32)  # where the photo's camera sees them
        self.surface_rgb = self.image[torch.as_tensor(np.flatnonzero(hit))]
        self.normal = normal_map(frags, self.posed, faces, camera).reshape(-1, 3)
        self.surface_normal = self.normal[hit]

    def rays(self, idx: np.ndarray, samples: int, generator: torch.Generator, warp=None, pose=None) -> RayBatch:
        """Stratified samples of the rays through flat pixel indices `idx`, mapped to canonical space.

        `warp` (torch (N, 3) -> (N, 3)): the photo's camera correction (`PhotoParams.warp`);
        `pose` ((N, 3), nearest posed triangle, barycentrics -> (N, 3)): its pose correction
        (`PhotoParams.pose_warp`). The nearest-surface blend transforms are taken at the warped
        points as constants, and applied in torch, so the canonical points are differentiable in
        both corrections."""
        cam = self.camera
        W = cam.width
        px = torch.as_tensor(idx % W, dtype=torch.float32) + 0.5
        py = torch.as_tensor(idx // W, dtype=torch.float32) + 0.5
        d_cam = torch.stack([(px - cam.K[0, 2]) / cam.K[0, 0], (py - cam.K[1, 2]) / cam.K[1, 1], torch.ones_like(px)], -1)
        c2w = cam.c2w
        dirs = d_cam @ c2w[:3, :3].T  # unnormalised: t is camera depth, matching near/far
        near = torch.as_tensor(self.near[idx])
        far = torch.as_tensor(self.far[idx])
        u = (torch.arange(samples, dtype=torch.float32) + torch.rand(len(idx), samples, generator=generator)) / samples
        t = near[:, None] + (far - near)[:, None] * u
        pts = (c2w[:3, 3] + dirs[:, None] * t[..., None]).reshape(-1, 3)
        if warp is not None:
            pts = warp(pts)
        mapping = self.space.to_canonical(pts.detach().numpy().astype(np.float64))
        canon, valid = mapping.apply(pts if pose is None else pose(pts, mapping.face, mapping.bary)), mapping.valid
        step = (far - near) / samples * dirs.norm(dim=-1)
        return RayBatch(
            points=canon.reshape(len(idx), samples, 3),
            valid=torch.as_tensor(valid.reshape(len(idx), samples)),
            deltas=step[:, None].expand(len(idx), samples).contiguous(),
            rgb=self.image[torch.as_tensor(idx)].float() / 255.0,
            label=torch.as_tensor(self.label[idx], dtype=torch.int8),
            posed=pts.detach().reshape(len(idx), samples, 3),
            trusted=torch.as_tensor(self.trusted[idx]),
            normal=torch.as_tensor(self.normal[idx]).float(),
        )

    def surface(self, n: int, generator: torch.Generator) -> SurfaceSample:
        """n random surface points of this photo's person pixels."""
        i = torch.randint(0, len(self.surface_points), (n,), generator=generator)
        k = i.numpy()
        return SurfaceSample(torch.as_tensor(self.surface_points[k]), self.surface_rgb[i].float() / 255.0,
                             torch.as_tensor(self.surface_posed[k]), self.surface_face[k], self.surface_bary[k],
                             torch.as_tensor(self.surface_normal[k]).float())

    def colour_at(self, pixels: torch.Tensor) -> torch.Tensor:
        """The photo's colours (N, 3) at pixel coordinates (N, 2) (x, y; bilinear, differentiable in them)."""
        W, H = self.camera.width, self.camera.height
        img = self.image.view(H, W, 3).permute(2, 0, 1)[None].float() / 255.0
        grid = torch.stack([2 * pixels[:, 0] / W - 1, 2 * pixels[:, 1] / H - 1], -1)
        out = torch.nn.functional.grid_sample(img, grid.view(1, 1, -1, 2).to(img), mode="bilinear",
                                              padding_mode="border", align_corners=False)
        return out[0, :, 0].T

    def nbytes(self) -> int:
        arrays = (self.near, self.far, self.label, self.trusted, self.person_idx, self.background_idx, self.posed, self.space.forward,
                  self.space.posed.ring, self.surface_points, self.surface_posed, self.surface_face, self.surface_bary,
                  self.normal, self.surface_normal)
        return int(sum(a.nbytes for a in arrays) + self.space.posed.tri.numel() * 4 + self.image.numel()
                   + self.surface_rgb.numel() + self.space.posed.tree.size * 64)


def normal_map(frags, posed: np.ndarray, faces: np.ndarray, camera: Camera) -> np.ndarray:
    """(H, W, 3) float16: the rasterized posed body's smooth normal at each pixel, in camera axes,
    turned towards the camera (two-sided, as light falls on whichever side is seen); 0 off the body."""
    v = torch.as_tensor(posed, dtype=torch.float32)
    f = torch.as_tensor(faces, dtype=torch.long)
    n = interpolate(frags, f, vertex_normals(v, f))
    n = n / n.norm(dim=-1, keepdim=True).clamp(min=1e-12)
    _, dirs = camera.rays()
    n = torch.where((n * dirs).sum(-1, keepdim=True) > 0, -n, n) @ camera.w2c[:3, :3].float().T
    return torch.where(frags.mask[..., None], n, torch.zeros_like(n)).numpy().astype(np.float16)


def blur_in_mask(image: np.ndarray, person: np.ndarray, sigma_px: float) -> np.ndarray:
    """`image` (HxWx3) with the person's pixels (`person`, HxW bool) replaced by their Gaussian
    average over the person only (normalised convolution: no background colour bleeds in);
    the rest unchanged."""
    m = person.astype(np.float32)
    num = cv2.GaussianBlur(np.asarray(image, np.float32) * m[..., None], (0, 0), sigma_px)
    den = cv2.GaussianBlur(m, (0, 0), sigma_px)[..., None]
    return np.where(person[..., None], num / np.maximum(den, 1e-6), image)


def seams(face: np.ndarray, depth: np.ndarray, face_limbs: np.ndarray, radius: int, jump: float = 0.05,
          limb_jump: float = 0.015) -> np.ndarray:
    """(H, W) bool: pixels within `radius` px of a seam of a rendered body (`face` -1 and `depth` 0
    where empty): neighbouring pixels whose depths step by more than `jump` m (one part in front
    of another), or by more than `limb_jump` m between two limbs (an arm against the trunk; where
    the surface runs on from trunk to arm at the shoulder, the depth does not step). Its
    silhouette is no seam. A negative radius marks nothing."""
    if radius < 0:
        return np.zeros(depth.shape, bool)
    on = face >= 0
    k = np.ones((3, 3), np.uint8)
    limb = np.where(on, face_limbs[np.maximum(face, 0)], -1).astype(np.float32)
    big = np.float32(1e3)
    lo_limb = cv2.erode(np.where(on, limb, big), k)  # neighbours' limbs, the empty ones left out
    hi_limb = cv2.dilate(np.where(on, limb, -big), k)
    d = depth.astype(np.float32)
    step = cv2.dilate(np.where(on, d, -big), k) - cv2.erode(np.where(on, d, big), k)
    edge = (on & (((hi_limb - lo_limb > 0.5) & (step > limb_jump)) | (step > jump))).astype(np.uint8)
    if radius > 0:
        edge = cv2.dilate(edge, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1)))
    return edge > 0


def composite_rays(sigma: torch.Tensor, rgb: torch.Tensor, deltas: torch.Tensor):
    """Standard emission-absorption compositing along (R, S) samples: (rgb (R,3) premultiplied, alpha (R,))."""
    a = 1.0 - torch.exp(-sigma * deltas)
    trans = torch.cumprod(torch.cat([torch.ones_like(a[:, :1]), 1.0 - a[:, :-1] + 1e-10], dim=1), dim=1)
    w = a * trans
    return (w[..., None] * rgb).sum(1), w.sum(1)
