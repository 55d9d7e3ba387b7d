"""A body's stature held at a given height, or read off an album's cameras. A person knows their
height; the photos alone cannot show absolute size (a taller body farther away projects the
same), but the cameras that took them can: someone else's phone is held at about the same height
whoever it photographs (a mirror selfie's is not: it follows the person's own chest)."""

from __future__ import annotations

import logging
import math

import numpy as np

from pfavatar.body.model import Body, BodyModel

log = logging.getLogger(__name__)

GIVEN_DOUBT = 0.3  # a given stature this far (as a fraction) from the cameras' own estimate is called into doubt


def hold_stature(model: BodyModel, body: Body, height_m: float, tolerance: float = 0.001, iters: int = 8) -> Body:
    """`body` with its stature parameter solved (secant steps inside the parameter's range) so
    that its stature is `height_m`; every other shape parameter is kept. A height the parameter
    cannot reach ends at the nearest end of its range, with a warning."""
    name = model.stature_parameter()
    lo, hi = model.shape_range(name)
    clamp = lambda v: min(max(v, lo), hi)  # noqa: E731
    x0, f0 = body.shape[name], body.stature - height_m
    x1 = clamp(x0 + 0.05 * (hi - lo) * (-1 if f0 > 0 else 1))
    best = body
    for _ in range(iters):
        if abs(best.stature - height_m) <= tolerance or x1 == x0:
            break
        cand = model.build({**body.shape, name: x1}, body.canonical_pose)
        f1 = cand.stature - height_m
        if abs(f1) < abs(best.stature - height_m):
            best = cand
        if f1 == f0:
            break
        x0, f0, x1 = x1, f1, clamp(x1 - f1 * (x1 - x0) / (f1 - f0))
    if abs(best.stature - height_m) > tolerance:
        log.warning("a stature of %.3f m is out of the body model's reach: the closest is %.3f m (%s = %.3f)",
                    height_m, best.stature, name, best.shape[name])
    else:
        log.info("stature held at %.4f m (target %.3f m): %s = %.4f", best.stature, height_m, name, best.shape[name])
    return best


def stature_from_cameras(stature_m: float, camera_heights: list[float], camera_height_m: float, camera_height_sd: float,
                         prior_sd: float, min_photos: int = 3) -> dict | None:
    """The stature an album's cameras imply, weighed against the typical adult's, or None with
    fewer than `min_photos` cameras. A body fitted at `stature_m` sees its cameras at
    `camera_heights` above its ground; a phone is held near `camera_height_m` (spread
    `camera_height_sd`) whoever it photographs, so the ratio of the two scales the body. In log
    stature: the cameras' estimate, its standard error from their own scatter (at least the
    prior's spread per camera), and the typical adult at `prior_sd`, combined by their
    precisions. A face close-up is taken at the face, whatever the stature: leave it out. A camera
    fitted at or below the body's ground (a failed fit) says nothing and is left out too."""
    heights = np.asarray(camera_heights, dtype=np.float64)
    h = np.log(heights[np.isfinite(heights) & (heights > 0)])
    if len(h) < min_photos:
        return None
    spread = max(float(h.std(ddof=1)), camera_height_sd / camera_height_m)
    cameras = math.log(stature_m) + math.log(camera_height_m) - math.log(float(np.exp(h).mean()))
    weight = prior_sd**2 / (prior_sd**2 + spread**2 / len(h))
    return {"value_m": round(math.exp(weight * cameras + (1 - weight) * math.log(stature_m)), 4),
            "cameras_m": round(math.exp(cameras), 4), "weight": round(weight, 3), "photos": len(h),
            "typical_m": round(stature_m, 4)}


def doubts_given(record: dict, factor: float = GIVEN_DOUBT) -> bool:
    """Whether a given stature (`record`: fit.json's `stature`, with the cameras' estimate) is
    more than `factor` off the stature the cameras alone imply: beyond their scatter on the
    synthetic albums (at most 24 % there), so most likely a typo."""
    implied = (record.get("cameras") or {}).get("cameras_m")
    return bool(record.get("given_m") and implied) and abs(math.log(implied / record["given_m"])) > math.log(1 + factor)


def stature_record(body: Body, height_m: float, held_m: float = 0.0, shape_given: bool = False) -> dict:
    """fit.json's `stature` block: the body's stature and where it came from: given (`height_m`),
    the given body shape's (`shape_given`), held at the class's typical adult (`held_m` without
    `height_m`), or fitted (none of these)."""
    source = "given" if height_m else "shape" if shape_given else "typical" if held_m else "fitted"
    return {"value_m": round(body.stature, 4), "given_m": height_m or None, "source": source}


def stature_line(record: dict, subject: str = "<subject>") -> str:
    """The summary's line on the avatar's size and where it came from. A stature nobody gave is
    the typical adult's, whatever the photos show (a taller body farther away projects the
    same), so the line says how to give it: an avatar off by 20 % in size is off everywhere."""
    if not record:
        return "body stature: not recorded"
    source = record.get("source")
    if source == "cameras":
        cam = record["cameras"]
        how = (f"read off the height of {cam['photos']} photos' cameras (no height given; set subjects.{subject}.height_m "
               "if you know it)")
    elif source == "given":
        how = f"the given height ({record['given_m']:.2f} m)"
        if doubts_given(record):
            how += (f"; the height of {record['cameras']['photos']} photos' cameras implies {record['cameras']['cameras_m']:.2f} m: "
                    f"check subjects.{subject}.height_m")
    else:
        how = {"shape": "the given body shape's", "ground_truth": "the synthetic album's truth",
               "typical": f"held at the typical adult's (no height given; set subjects.{subject}.height_m)",
               "fitted": "fitted from the typical adult's (no height given, and photos cannot show absolute size; "
                         f"set subjects.{subject}.height_m)"}.get(source, str(source))
    return f"body stature {record['value_m']:.2f} m: {how}"
