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
them together, as a render that covers little can score well on what it does cover. The mask
alone never sees a render that spills past the person, so a wider avatar always scores better in
it: `psnr_union` composites the render over the photo itself and scores the union of the mask
and the render's cover (spill over the background costs as a gap in the person does), and
`mask_iou` is the cover's IoU with the mask. A held-out photo was taken under its own light and
white balance, which no other photo can predict: `psnr_union_matched` first fits the photo's own
colour transform and key light (the model every trained photo gets, `pfavatar.avatar.photo_params`:
ten numbers against the photo's thousands of pixels) with the avatar held, as NeRF-W scores its test
images, so a field that learned the colour under the lights is not scored against the one photo's
shading it left out. `unseen`
(the share of the mask where the fitted body shows surface no trained photo saw,
`pfavatar.body.coverage`) and `psnr_unseen` (the PSNR there) score what the avatar had to
invent rather than copy: the back of an album of front views. The other figures render the
avatar as it is, with the identity transform and no light. The untextured fitted body is scored
the same way, so the avatar's gain over its starting point is visible on real albums too.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from pfavatar.avatar.animation import Avatar, render_posed
from pfavatar.avatar.photo_params import AppearanceConfig, PhotoParams, RefineConfig
from pfavatar.avatar.photo_rays import normal_map
from pfavatar.avatar.posed import PosedRenderConfig
from pfavatar.body.album_fit import AlbumFit, PhotoFit
from pfavatar.body.camera import Camera
from pfavatar.body.coverage import observed_faces
from pfavatar.body.model import Body, Pose
from pfavatar.body.raster import rasterize
from pfavatar.evaluate.metrics import LpipsVgg, lpips_map, psnr, ssim_map
from pfavatar.io.images import read_image

METRICS = ("psnr", "ssim", "lpips", "coverage", "psnr_covered", "unseen", "psnr_unseen", "mask_iou", "psnr_union",
           "psnr_union_matched")
MATCH_STEPS = 150  # Adam steps that fit a held-out photo's colour transform and light
MATCH_PIXELS = 4096  # pixels (evenly spaced over the covered mask) they are fitted on: ten numbers need no more


def masked_scores(pred: np.ndarray, opacity: np.ndarray, photo: np.ndarray, mask: np.ndarray,
                  lpips: LpipsVgg | None = None, unseen: np.ndarray | None = None) -> dict:
    """PSNR, SSIM and LPIPS (None without the network) of `pred` against `photo` (HxWx3 in [0, 1])
    inside `mask` (HxW bool); the share of the mask where the render's `opacity` (HxW) exceeds
    one half, and the PSNR there (nan where it covers nothing); the same for the `unseen` pixels
    (HxW bool: surface no trained photo saw; none when not given); `mask_iou` of that cover against
    the mask and `psnr_union`, `pred` (over white) recomposited over the photo and scored over the
    union of the mask and the cover."""
    _, s_map = ssim_map(pred, photo)
    drawn = np.asarray(opacity) > 0.5
    covered = mask & drawn
    union = mask | drawn
    unseen = mask & (np.zeros_like(mask) if unseen is None else np.asarray(unseen, bool))
    share = max(int(mask.sum()), 1)
    return {"psnr": psnr(pred, photo, mask=mask), "ssim": float(s_map[mask].mean()),
            "lpips": float(lpips_map(lpips, pred, photo)[mask].mean()) if lpips is not None else None,
            "coverage": float(covered.sum() / share), "psnr_covered": psnr(pred, photo, mask=covered),
            "unseen": float(unseen.sum() / share), "psnr_unseen": psnr(pred, photo, mask=unseen),
            "mask_iou": float(covered.sum() / max(int(union.sum()), 1)), "psnr_union": union_psnr(pred, opacity, photo, mask)}


def union_psnr(pred: np.ndarray, opacity: np.ndarray, photo: np.ndarray, mask: np.ndarray) -> float:
    """PSNR of `pred` (over white) recomposited over `photo`, over the union of `mask` and the
    render's cover (`opacity` above one half)."""
    over_photo = pred + (1.0 - np.asarray(opacity, np.float32))[..., None] * (photo - 1.0)
    return psnr(over_photo, photo, mask=mask | (np.asarray(opacity) > 0.5))


def body_pixels(body: Body, pose: Pose, camera: Camera, seen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """At the camera's size: (H, W) bool, pixels where the posed body shows a triangle outside
    `seen` (F,) bool; and (H, W, 3) the body's normal at each pixel in camera axes (`normal_map`;
    0 off the body)."""
    with torch.no_grad():
        posed = body.pose(pose).vertices.float()
        frags = rasterize(camera, posed, body.faces)
    face = frags.face.numpy()
    return (face >= 0) & ~seen[np.maximum(face, 0)], normal_map(frags, posed.numpy(), body.faces.numpy(), camera).astype(np.float32)


def matched_render(pred: np.ndarray, opacity: np.ndarray, photo: np.ndarray, mask: np.ndarray, normal: np.ndarray,
                   steps: int = MATCH_STEPS) -> np.ndarray:
    """`pred` (over white, HxWx3) through the colour transform and key light (`AppearanceConfig()`,
    held to the identity as in training) that best match it to `photo` where the render covers the
    mask (`MATCH_PIXELS` of its pixels); `normal` (HxWx3): the fitted body's normals the pixels show."""
    alpha = torch.as_tensor(np.asarray(opacity, np.float32)).reshape(-1)
    colour = torch.as_tensor(np.asarray(pred, np.float32)).reshape(-1, 3) - (1 - alpha)[:, None]  # premultiplied
    n = torch.as_tensor(np.asarray(normal, np.float32)).reshape(-1, 3)
    covered = np.flatnonzero(mask.reshape(-1) & (alpha.numpy() > 0.5))
    if not len(covered):
        return np.asarray(pred, np.float32)
    fit = torch.as_tensor(covered[np.linspace(0, len(covered) - 1, min(len(covered), MATCH_PIXELS)).astype(int)])
    cfg = AppearanceConfig()
    body = n[fit][n[fit].abs().sum(-1) > 0]
    sample = body[torch.linspace(0, len(body) - 1, 2048).long()] if len(body) else torch.zeros(2048, 3)
    params = PhotoParams(1, np.zeros((1, 3)), cfg, RefineConfig(), normals=sample[None].numpy())
    opt = torch.optim.Adam(params.param_groups())
    target = torch.as_tensor(np.asarray(photo, np.float32)).reshape(-1, 3)[fit]
    which = torch.zeros(len(fit), dtype=torch.long)
    for _ in range(steps):
        shown = params.colour(which, colour[fit], alpha[fit], n[fit]) + (1 - alpha[fit])[:, None]
        loss = (shown - target).square().sum(-1).mean() + cfg.weight * params.colour_prior()
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        all_ = torch.zeros(len(alpha), dtype=torch.long)
        out = (params.colour(all_, colour, alpha, n) + (1 - alpha)[:, None]).clamp(0, 1)
    return out.reshape(pred.shape).numpy()


def held_out_photos(album_report: list[dict], fit: dict, samples: dict, data_root: Path, body, size: int = 0) -> list[dict]:
    """{"id", "image", "mask" (bool), "pose", "camera", "unseen", "normal"} of each photo BoothAvatar
    held out, at longer side `size` (0: the album term's resolution, from album_report.json), with its
    fitted pose and camera (fit.json), the pixels showing surface no trained photo saw and the
    fitted body's normals (`body_pixels`)."""
    fits = {p["id"]: p for p in fit["photos"]}
    paths = {s["id"]: s for s in samples["samples"]}
    held = [r for r in album_report if r.get("holdout")]
    if not held:
        return []
    trained = [r["id"] for r in album_report if r.get("used") and not r.get("holdout")]
    pose_of = {i: Pose.from_json(fits[i]["pose"], body.joint_names) for i in trained + [r["id"] for r in held]}
    trained_fit = AlbumFit(body, [PhotoFit(i, pose_of[i], Camera.from_json(fits[i]["camera"]), used=True) for i in trained])
    seen = observed_faces(trained_fit, {i: read_image(data_root / paths[i]["mask"], "gray") > 0.5 for i in trained})
    out = []
    for row in held:
        W, H = int(row["width"]), int(row["height"])
        if size:
            W, H = max(8, round(W * size / max(W, H))), max(8, round(H * size / max(W, H)))
        s, camera = paths[row["id"]], Camera.from_json(fits[row["id"]]["camera"]).resized(W, H)
        unseen, normal = body_pixels(body, pose_of[row["id"]], camera, seen)
        out.append({"id": row["id"], "image": read_image(data_root / s["image"], "rgb", (W, H)),
                    "mask": read_image(data_root / s["mask"], "gray", (W, H)) > 0.5, "pose": pose_of[row["id"]],
                    "camera": camera, "unseen": unseen, "normal": normal})
    return out


def holdout_scores(avatar: Avatar, photos: list[dict], render_cfg, lpips: LpipsVgg | None = None,
                   posed_cfg: PosedRenderConfig = PosedRenderConfig()) -> dict:
    """{"photos": [{"id", *METRICS}], "mean": {*METRICS}} of `avatar` on the held-out `photos`."""
    rows = []
    for p in photos:
        out = render_posed(avatar, p["pose"], p["camera"], render_cfg, posed_cfg)
        row = masked_scores(out["rgb"], out["opacity"], p["image"], p["mask"], lpips, p.get("unseen"))
        matched = matched_render(out["rgb"], out["opacity"], p["image"], p["mask"], p["normal"])
        row["psnr_union_matched"] = union_psnr(matched, out["opacity"], p["image"], p["mask"])
        rows.append({"id": p["id"], **row})
    return {"photos": rows, "mean": {k: _mean([r[k] for r in rows]) for k in METRICS}}


def _mean(values: list) -> float | None:
    """The photos' mean of one score, over the photos that have it (a photo with no unseen pixel
    has no psnr_unseen); None when a photo lacks the network or none has it."""
    if not values or any(v is None for v in values):
        return None
    known = [v for v in values if not np.isnan(v)]
    return float(np.mean(known)) if known else float("nan")



def load_holdout_inputs(avatar_dir: Path, bodyfit_dir: Path, prep_dir: Path, body, size: int = 0) -> list[dict]:
    """The held-out photos of a BoothAvatar output (`avatar_dir`), from the stage outputs the render stage reads."""
    report = json.loads((Path(avatar_dir) / "album_report.json").read_text())
    fit = json.loads((Path(bodyfit_dir) / "fit.json").read_text())
    samples = json.loads((Path(prep_dir) / "samples.json").read_text())
    return held_out_photos(report, fit, samples, Path(prep_dir).parent.parent, body, size)
