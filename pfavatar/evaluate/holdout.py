"""The quality figure without ground truth: how well the avatar predicts album photos it never trained on.

BoothAvatar leaves `boothavatar.album.holdout` usable photos out of every album term (marked
`holdout` in its album_report.json). Here each is rendered through its fitted body pose and
camera (`pfavatar.body.fit`; the posed rendering of `pfavatar.avatar.animation`), over white, and
scored against the photo inside its person mask: PSNR over the mask's pixels, SSIM and LPIPS as
the means of their per-pixel maps over the mask (as the `union` protocol of
`pfavatar.evaluate.metrics`). Where the render does not reach the person (a photo fitted too
small or off to one side), the white background is scored against the photo and dominates the
PSNR whatever the texture: `coverage` (the share of the mask the render covers) and
`psnr_covered` (PSNR over the covered part) tell a registration error from a texture one; read
them together, as a render that covers little can score well on what it does cover. A held-out
photo has no learned colour transform: the avatar renders with the identity, as it does
everywhere. The untextured fitted body is scored the same way, so the avatar's gain over its
starting point is visible on real albums too.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pfavatar.avatar.animation import Avatar, render_posed
from pfavatar.avatar.posed import PosedRenderConfig
from pfavatar.body.camera import Camera
from pfavatar.body.model import Pose
from pfavatar.evaluate.metrics import LpipsVgg, lpips_map, psnr, ssim_map
from pfavatar.io.images import read_image

METRICS = ("psnr", "ssim", "lpips", "coverage", "psnr_covered")


def masked_scores(pred: np.ndarray, opacity: np.ndarray, photo: np.ndarray, mask: np.ndarray,
                  lpips: LpipsVgg | None = None) -> dict:
    """PSNR, SSIM and LPIPS (None without the network) of `pred` against `photo` (HxWx3 in [0, 1])
    inside `mask` (HxW bool); the share of the mask where the render's `opacity` (HxW) exceeds
    one half, and the PSNR there (nan where it covers nothing)."""
    _, s_map = ssim_map(pred, photo)
    covered = mask & (np.asarray(opacity) > 0.5)
    return {"psnr": psnr(pred, photo, mask=mask), "ssim": float(s_map[mask].mean()),
            "lpips": float(lpips_map(lpips, pred, photo)[mask].mean()) if lpips is not None else None,
            "coverage": float(covered.sum() / max(int(mask.sum()), 1)), "psnr_covered": psnr(pred, photo, mask=covered)}


def held_out_photos(album_report: list[dict], fit: dict, samples: dict, data_root: Path, body, size: int = 0) -> list[dict]:
    """{"id", "image", "mask" (bool), "pose", "camera"} of each photo BoothAvatar held out, at
    longer side `size` (0: the album term's resolution, from album_report.json), with its fitted
    pose and camera (fit.json)."""
    fits = {p["id"]: p for p in fit["photos"]}
    paths = {s["id"]: s for s in samples["samples"]}
    out = []
    for row in (r for r in album_report if r.get("holdout")):
        W, H = int(row["width"]), int(row["height"])
        if size:
            W, H = max(8, round(W * size / max(W, H))), max(8, round(H * size / max(W, H)))
        s, pf = paths[row["id"]], fits[row["id"]]
        out.append({"id": row["id"], "image": read_image(data_root / s["image"], "rgb", (W, H)),
                    "mask": read_image(data_root / s["mask"], "gray", (W, H)) > 0.5,
                    "pose": Pose.from_json(pf["pose"], body.joint_names), "camera": Camera.from_json(pf["camera"]).resized(W, H)})
    return out


def holdout_scores(avatar: Avatar, photos: list[dict], render_cfg, lpips: LpipsVgg | None = None,
                   posed_cfg: PosedRenderConfig = PosedRenderConfig()) -> dict:
    """{"photos": [{"id", *METRICS}], "mean": {*METRICS}} of `avatar` on the held-out `photos`."""
    rows = []
    for p in photos:
        out = render_posed(avatar, p["pose"], p["camera"], render_cfg, posed_cfg)
        rows.append({"id": p["id"], **masked_scores(out["rgb"], out["opacity"], p["image"], p["mask"], lpips)})
    mean = {k: None if not rows or any(r[k] is None for r in rows) else float(np.mean([r[k] for r in rows])) for k in METRICS}
    return {"photos": rows, "mean": mean}


def load_holdout_inputs(avatar_dir: Path, bodyfit_dir: Path, prep_dir: Path, body, size: int = 0) -> list[dict]:
    """The held-out photos of a BoothAvatar output (`avatar_dir`), from the stage outputs the render stage reads."""
    report = json.loads((Path(avatar_dir) / "album_report.json").read_text())
    fit = json.loads((Path(bodyfit_dir) / "fit.json").read_text())
    samples = json.loads((Path(prep_dir) / "samples.json").read_text())
    return held_out_photos(report, fit, samples, Path(prep_dir).parent.parent, body, size)
