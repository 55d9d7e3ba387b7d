"""Colours for the canonical surface that no training photo saw.

Where no photo looked, the field's colour is whatever its hash grid extrapolates (SDS with real
weights invents something; the tiny model, nothing), so the back of an album of front views
renders as a blotchy guess. A garment continues around the body, though: the unseen back of a
top is most likely the colour of the same top where the photos saw it. `SurfaceFill` gives each
unseen vertex the colour of the seen vertex geodesically nearest to it on the same garment and
limb (`garment_groups`), and the album term holds the field's colour on unseen triangles to it
(`album.fill_weight`). Seen colours are first averaged over `album.fill_smooth` metres: a
pattern's phase does not carry around the body, its mean colour does, and the mean is also what
predicts an unseen pattern best. Built from the trained photos only: held-out photos never
reach it.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from pfavatar.body.coverage import triangle_areas
from pfavatar.body.model import PARTS, Body
from pfavatar.body.outfit_regions import OUTFIT_REGIONS, limb_labels, outfit_mask

MIN_WEIGHT = 0.5  # a vertex is seen once this much pixel weight (barycentric) reached it
SMOOTH_NEIGHBOURS = 32  # seen vertices averaged per seen vertex (within fill_smooth)


def garment_groups(body: Body) -> np.ndarray:
    """(V,) int: which garment and limb each canonical vertex belongs to; a colour is carried
    only within a group (a sleeve's colour never reaches the trousers, nor the left arm's the
    right leg's)."""
    region = np.full(len(body.vertices), len(OUTFIT_REGIONS) + 2, np.int64)
    for k, name in enumerate(OUTFIT_REGIONS):
        region[outfit_mask(body, name).numpy()] = k
    region[body.region_mask("face").numpy()] = len(OUTFIT_REGIONS)
    hands = np.char.endswith(np.asarray(PARTS)[body.part_labels.numpy()].astype(str), "_hand")
    region[hands] = len(OUTFIT_REGIONS) + 1
    return region * 5 + limb_labels(body).numpy()


def _edges(vertices: np.ndarray, faces: np.ndarray, keep: np.ndarray) -> coo_matrix:
    """The mesh's edge graph, weighted by length, with only the edges `keep` (V, V) -> bool allows."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = e[keep(e[:, 0], e[:, 1])]
    w = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1) + 1e-9
    V = len(vertices)
    return coo_matrix((w, (e[:, 0], e[:, 1])), shape=(V, V)).tocsr()


def _nearest_source(graph, sources: np.ndarray) -> np.ndarray:
    """(V,) the source vertex nearest to each vertex along the graph (-1: none reachable)."""
    _, _, nearest = dijkstra(graph, directed=False, indices=sources, min_only=True, return_predecessors=True)
    return nearest


def fill_colours(body: Body, colours: np.ndarray, seen: np.ndarray, smooth: float) -> np.ndarray:
    """(V, 3) colours: seen vertices' (`colours`, `seen` (V,) bool) averaged over `smooth` m
    within their group; every unseen vertex takes its group's geodesically nearest seen vertex's
    (any group's where its own has none seen, the album's mean where nothing is reachable)."""
    v = body.vertices.numpy().astype(np.float64)
    faces = body.faces.numpy()
    group = garment_groups(body)
    out = np.zeros((len(v), 3))
    if not seen.any():
        return out
    smoothed = colours.astype(np.float64).copy()
    for g in np.unique(group[seen]):
        idx = np.flatnonzero(seen & (group == g))
        if smooth > 0 and len(idx) > 1:
            dist, nb = cKDTree(v[idx]).query(v[idx], k=min(SMOOTH_NEIGHBOURS, len(idx)), distance_upper_bound=smooth)
            ok = np.isfinite(dist)
            smoothed[idx] = (np.where(ok[..., None], colours[idx][np.minimum(nb, len(idx) - 1)], 0).sum(1)
                             / ok.sum(1, keepdims=True))
    sources = np.flatnonzero(seen)
    nearest = _nearest_source(_edges(v, faces, lambda a, b: group[a] == group[b]), sources)
    stray = nearest < 0
    if stray.any():
        anywhere = _nearest_source(_edges(v, faces, lambda a, b: np.ones(len(a), bool)), sources)
        nearest = np.where(stray, anywhere, nearest)
    out[:] = colours[seen].mean(0)
    reach = nearest >= 0
    out[reach] = smoothed[nearest[reach]]
    out[seen] = smoothed[seen]
    return out


class SurfaceFill:
    """The unseen triangles of the canonical body and the colours `fill_colours` gives them."""

    def __init__(self, body: Body, colours: np.ndarray, weight: np.ndarray, smooth: float):
        """`colours` (V, 3): the trained photos' mean colour per canonical vertex; `weight` (V,): how
        much pixel weight reached each."""
        seen = weight >= MIN_WEIGHT
        self.seen_share = float(seen.mean())
        fill = fill_colours(body, colours, seen, smooth)
        faces = body.faces.numpy()
        unseen = ~seen[faces].any(1)  # no corner seen: the surface-colour term never reaches it
        v = body.vertices.numpy().astype(np.float64)
        area = triangle_areas(v, faces[unseen])
        self.triangles = torch.as_tensor(v[faces[unseen]], dtype=torch.float32)  # (U, 3, 3)
        self.colours = torch.as_tensor(fill[faces[unseen]], dtype=torch.float32)  # (U, 3, 3) corner colours
        self.area = torch.as_tensor(area / max(area.sum(), 1e-12), dtype=torch.float64)

    def __len__(self) -> int:
        return len(self.triangles)

    def sample(self, n: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """n canonical points (n, 3) on unseen triangles (area-weighted) and their fill colours (n, 3)."""
        t = torch.multinomial(self.area, n, replacement=True, generator=generator)
        r = torch.rand(n, 2, generator=generator)
        flip = r.sum(1) > 1
        r = torch.where(flip[:, None], 1 - r, r)
        bary = torch.stack([1 - r.sum(1), r[:, 0], r[:, 1]], 1)
        return (bary[..., None] * self.triangles[t]).sum(1), (bary[..., None] * self.colours[t]).sum(1)


def seen_colours(num_vertices: int, faces: np.ndarray, sources) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) mean colour and (V,) pixel weight per canonical vertex over the photo sources'
    surface pixels (`PhotoSource.surface_face`, `surface_bary`, `surface_rgb`), each pixel's
    colour going to its triangle's corners by its barycentrics."""
    total = np.zeros((num_vertices, 3))
    weight = np.zeros(num_vertices)
    for src in sources:
        tri = faces[src.surface_face]
        rgb = src.surface_rgb.numpy().astype(np.float64) / 255.0
        for k in range(3):
            w = src.surface_bary[:, k].astype(np.float64)
            np.add.at(total, tri[:, k], w[:, None] * rgb)
            np.add.at(weight, tri[:, k], w)
    return total / np.maximum(weight, 1e-9)[:, None], weight
