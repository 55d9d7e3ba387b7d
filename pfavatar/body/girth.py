"""The body's girth from the album's masks: the shape parameter of body fat moved until the fitted
bodies cover as much of each photo as its person mask does.

A silhouette chamfer cannot tell a misplaced limb from a wide one: where the fitted pose is a
little off, a wider body covers both the true and the fitted place, so fitted shapes drift wide
(on synthetic albums the fit's own chamfer, left free of its prior, took bodies of true weight
0.25-0.30 to 0.6-1.0), and with the prior they stay where they started. The area a body covers
in a photo barely moves when a limb is misplaced, only when it is wider or narrower, so the
median over photos of mask area / fitted silhouette area measures the girth the pose errors hide.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from pfavatar.body.camera import Camera
from pfavatar.body.fit_terms import silhouette
from pfavatar.body.model import Body, BodyModel, Pose
from pfavatar.body.stature import hold_stature

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GirthView:
    """One fitted photo: its pose, its camera at the mask's resolution and its person mask there."""

    pose: Pose
    camera: Camera
    mask: np.ndarray  # (H, W) bool, the camera's size


def area_ratio(body: Body, views: list[GirthView]) -> float:
    """Median over views of the mask's area over the posed body's silhouette area."""
    ratios = [v.mask.sum() / max(int(silhouette(body, v.pose, v.camera).sum()), 1) for v in views]
    return float(np.median(ratios))


def fit_girth(model: BodyModel, body: Body, views: list[GirthView], held_m: float = 0.0,
              tolerance: float = 0.005, iters: int = 8) -> tuple[Body, dict]:
    """`body` with the model's girth parameter solved (secant steps inside its range) so that the
    median area ratio over `views` is 1; its stature is held at `held_m` when given. Returns the
    body and fit.json's `girth` record (the parameter, its values, the ratios before and after)."""
    name = model.girth_parameter()
    lo, hi = model.shape_range(name)
    clamp = lambda v: min(max(v, lo), hi)  # noqa: E731

    def build(value: float) -> Body:
        cand = model.build({**body.shape, name: value}, body.canonical_pose)
        return hold_stature(model, cand, held_m) if held_m else cand

    x0, f0 = body.shape[name], area_ratio(body, views) - 1.0
    record = {"parameter": name, "start": round(x0, 4), "area_ratio_start": round(f0 + 1.0, 4), "photos": len(views)}
    best, best_f = body, f0
    x1 = clamp(x0 + 0.1 * (hi - lo) * (1 if f0 > 0 else -1))  # a body covering too little is too narrow
    for _ in range(iters):
        if abs(best_f) <= tolerance or x1 == x0:
            break
        cand = build(x1)
        f1 = area_ratio(cand, views) - 1.0
        if abs(f1) < abs(best_f):
            best, best_f = cand, f1
        if f1 == f0:
            break
        x0, f0, x1 = x1, f1, clamp(x1 - f1 * (x1 - x0) / (f1 - f0))
    record.update(value=round(best.shape[name], 4), area_ratio=round(best_f + 1.0, 4))
    log.info("girth: %s %.3f -> %.3f (median mask / body area %.3f -> %.3f over %d photos)", name, record["start"],
             record["value"], record["area_ratio_start"], record["area_ratio"], len(views))
    return best, record
