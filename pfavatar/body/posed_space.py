"""Posed space -> canonical space: the one mapping the album term, animation and reenactment share.

A posed point goes back to the canonical A-pose by inverse skinning from the nearest point
on the POSED body surface: the closest triangle (searched in the one-ring of the nearest
posed vertex), its three vertices' canonical -> posed LBS transforms blended with the
closest point's barycentrics (AvatarCraft, DreamWaltz-G), then inverted. Blending over the
triangle rather than taking one vertex's transform keeps the mapping continuous across
triangle edges, so a bent elbow does not tear the field into vertex-sized cells. Points
farther than `max_distance` from the posed surface are outside the avatar (empty space).

Where body parts touch in a pose (a hand on the hip), the nearest posed surface can belong to
the wrong part; with `round_trip_tolerance` > 0 a canonical point that does not skin forward
(with its own nearest canonical triangle's blend) back to within that distance is dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial import cKDTree


def closest_on_triangles(p: torch.Tensor, a: torch.Tensor, b: torch.Tensor, c: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Closest points of triangles (a, b, c) to points p, all (..., 3): (squared distance (...), barycentrics (..., 3)).

    Ericson's region test (Real-Time Collision Detection 5.1.5), vectorized in torch (the hot
    loop of posed rendering); degenerate triangles fall back to their first vertex."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp = p - b
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    cp = p - c
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    denom = 1.0 / (va + vb + vc)
    v, w = vb * denom, vc * denom  # interior
    t_ab, t_ac = d1 / (d1 - d3), d2 / (d2 - d6)
    t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    zero = torch.zeros_like(v)
    bary = torch.stack([1 - v - w, v, w], -1)
    regions = [  # later rows win: vertex regions last
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), torch.stack([1 - t_ab, t_ab, zero], -1)),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), torch.stack([1 - t_ac, zero, t_ac], -1)),
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), torch.stack([zero, 1 - t_bc, t_bc], -1)),
        ((d1 <= 0) & (d2 <= 0), p.new_tensor([1.0, 0.0, 0.0])),
        ((d3 >= 0) & (d4 <= d3), p.new_tensor([0.0, 1.0, 0.0])),
        ((d6 >= 0) & (d5 <= d6), p.new_tensor([0.0, 0.0, 1.0])),
    ]
    for cond, value in regions:
        bary = torch.where(cond[..., None], value, bary)
    bary = torch.where(torch.isfinite(bary).all(-1, keepdim=True), bary, p.new_tensor([1.0, 0.0, 0.0]))
    q = bary[..., :1] * a + bary[..., 1:2] * b + bary[..., 2:] * c
    return ((p - q) ** 2).sum(-1), bary


class SurfaceQuery:
    """Nearest surface point of a fixed triangle mesh: (face, barycentrics, distance) per query point."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.vertices = np.asarray(vertices, np.float64)
        self.faces = np.asarray(faces, np.int64)
        self.tree = cKDTree(self.vertices)
        # one-ring of every vertex, padded with -1 (a face index never used)
        V = len(self.vertices)
        owner = self.faces.reshape(-1)
        face_of = np.repeat(np.arange(len(self.faces)), 3)
        order = np.argsort(owner, kind="stable")
        owner, face_of = owner[order], face_of[order]
        counts = np.bincount(owner, minlength=V)
        start = np.concatenate([[0], np.cumsum(counts)[:-1]])
        ring = np.full((V, max(1, int(counts.max()))), -1, np.int32)
        ring[owner, np.arange(len(owner)) - start[owner]] = face_of
        self.ring = ring
        self.tri = torch.as_tensor(self.vertices[self.faces], dtype=torch.float32)  # (F, 3, 3)

    def query(self, points: np.ndarray, upper_bound: float = np.inf):
        """(face (N,) int, -1 when beyond `upper_bound` of every vertex; barycentrics (N, 3); distance (N,))."""
        points = np.asarray(points, np.float64)
        n = len(points)
        face = np.full(n, -1, np.int64)
        bary = np.zeros((n, 3))
        dist = np.full(n, np.inf)
        vdist, nearest = self.tree.query(points, distance_upper_bound=upper_bound, workers=-1)
        near = np.flatnonzero(np.isfinite(vdist))
        if not len(near):
            return face, bary, dist
        cand = torch.as_tensor(self.ring[nearest[near]])  # (n, K)
        tri = self.tri[cand.clamp(min=0)]  # (n, K, 3, 3), relative to the query points' nearest vertex
        origin = self.vertices[nearest[near]]
        p = torch.as_tensor(points[near] - origin, dtype=torch.float32)[:, None]
        d2, b = closest_on_triangles(p, *(tri[..., i, :] - torch.as_tensor(origin, dtype=torch.float32)[:, None] for i in range(3)))
        d2 = torch.where(cand >= 0, d2, torch.inf)
        k = d2.argmin(1)
        rows = torch.arange(len(near))
        face[near], bary[near] = cand[rows, k].numpy(), b[rows, k].double().numpy()
        dist[near] = np.sqrt(d2[rows, k].double().numpy())
        return face, bary, dist


@dataclass
class Mapping:
    """Posed points' canonical affine maps: canonical = inverse[:, :, :3] @ posed + inverse[:, :, 3]."""

    inverse: np.ndarray  # (N, 3, 4) float32 posed -> canonical (identity where not valid)
    valid: np.ndarray  # (N,) bool: within max_distance of the posed surface (and round-trip consistent)
    distance: np.ndarray  # (N,) distance to the posed surface (inf when far beyond max_distance)
    face: np.ndarray  # (N,) the nearest posed triangle (-1 when far beyond max_distance)
    bary: np.ndarray  # (N, 3) the nearest point's barycentrics in it

    def apply(self, points):
        """Apply the maps to the posed points (numpy or torch, differentiable in torch)."""
        if isinstance(points, torch.Tensor):
            A = torch.as_tensor(self.inverse, device=points.device, dtype=points.dtype)
            return (A[:, :, :3] @ points[..., None])[..., 0] + A[:, :, 3]
        return np.einsum("nij,nj->ni", self.inverse[:, :, :3], points) + self.inverse[:, :, 3]


class PosedSpace:
    """One posed body (a pose of a canonical body): maps posed points to canonical ones."""

    def __init__(self, canonical_vertices: np.ndarray, faces: np.ndarray, posed_vertices: np.ndarray,
                 vertex_transforms: np.ndarray, max_distance: float, round_trip_tolerance: float = 0.0):
        """vertex_transforms (V, 4, 4): each vertex's canonical -> posed LBS transform."""
        if max_distance <= 0:
            raise ValueError(f"max_distance must be > 0, got {max_distance}")
        self.max_distance, self.round_trip_tolerance = float(max_distance), float(round_trip_tolerance)
        self.faces = np.asarray(faces, np.int64)
        self.posed_vertices = np.asarray(posed_vertices, np.float64)
        self.forward = np.ascontiguousarray(np.asarray(vertex_transforms, np.float32)[:, :3, :])
        self.posed = SurfaceQuery(self.posed_vertices, self.faces)
        self.canonical_vertices = np.asarray(canonical_vertices, np.float64)
        self._canonical: SurfaceQuery | None = None
        # a point within d of a triangle is within d + the triangle's longest edge of one of its vertices
        e = self.posed_vertices[self.faces] - self.posed_vertices[np.roll(self.faces, 1, axis=1)]
        self._longest_edge = float(np.linalg.norm(e, axis=-1).max())

    @classmethod
    def of(cls, body, pose, max_distance: float, round_trip_tolerance: float = 0.0) -> "PosedSpace":
        """The space of `body` (a `pfavatar.body.model.Body`) in `pose`."""
        posed = body.pose(pose)
        return cls(body.vertices.numpy(), body.faces.numpy(), posed.vertices.numpy(), posed.vertex_transforms.numpy(),
                   max_distance, round_trip_tolerance)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Box of the posed space the avatar can occupy (the posed body grown by max_distance)."""
        return self.posed_vertices.min(0) - self.max_distance, self.posed_vertices.max(0) + self.max_distance

    def _blend(self, faces: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """(N, 3, 4) canonical -> posed transforms blended over each point's triangle."""
        return np.einsum("nk,nkij->nij", bary, self.forward[self.faces[faces]].astype(np.float64))

    def forward_transforms(self, canonical_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Canonical points' (N, 3, 4) forward transforms, from their nearest CANONICAL triangle, and the distance to it."""
        if self._canonical is None:
            self._canonical = SurfaceQuery(self.canonical_vertices, self.faces)
        face, bary, dist = self._canonical.query(canonical_points)
        return self._blend(face, bary), dist

    def skin(self, canonical_points: np.ndarray) -> np.ndarray:
        """Forward skinning: canonical points -> posed points (nearest canonical triangle's blend)."""
        T, _ = self.forward_transforms(canonical_points)
        return np.einsum("nij,nj->ni", T[:, :, :3], canonical_points) + T[:, :, 3]

    def to_canonical(self, points: np.ndarray, max_distance: float | None = None) -> Mapping:
        """Posed points (N, 3) -> their canonical maps; points beyond `max_distance` (default: the
        space's cut-off) are not valid."""
        points = np.asarray(points, np.float64)
        n = len(points)
        cut = self.max_distance if max_distance is None else float(max_distance)
        face, bary, dist = self.posed.query(points, cut + self._longest_edge)
        valid = dist <= cut
        inverse = np.zeros((n, 3, 4), np.float32)
        inverse[:, :, :3] = np.eye(3, dtype=np.float32)
        idx = np.flatnonzero(valid)
        if len(idx):
            T = self._blend(face[idx], bary[idx])
            R_inv = np.linalg.inv(T[:, :, :3])
            inverse[idx, :, :3] = R_inv
            inverse[idx, :, 3] = -np.einsum("nij,nj->ni", R_inv, T[:, :, 3])
            if self.round_trip_tolerance > 0:
                canon = np.einsum("nij,nj->ni", inverse[idx, :, :3], points[idx]) + inverse[idx, :, 3]
                back = self.skin(canon)
                valid[idx] = np.linalg.norm(back - points[idx], axis=1) <= self.round_trip_tolerance
        return Mapping(inverse, valid, dist, face, bary)
