"""Held-out photos are scored inside their person mask, and over the union with the render's cover."""

import math

import numpy as np
import pytest

from pfavatar.body.camera import Camera
from pfavatar.body.model import Pose
from pfavatar.evaluate.holdout import body_pixels, masked_scores, matched_render
from pfavatar.evaluate.metrics import psnr


def test_scores_count_only_the_person_mask():
    photo = np.random.default_rng(0).uniform(0.2, 0.8, (48, 32, 3)).astype(np.float32)
    mask = np.zeros((48, 32), bool)
    mask[10:40, 8:24] = True
    pred = np.where(mask[..., None], photo + 0.1, 1.0).astype(np.float32)  # 0.1 off on the person, anything off it
    opaque = np.ones((48, 32))
    s = masked_scores(pred, opaque, photo, mask)
    assert s["psnr"] == pytest.approx(20.0, abs=1e-3) and s["lpips"] is None
    assert s["coverage"] == 1.0 and s["psnr_covered"] == pytest.approx(s["psnr"])
    perfect = masked_scores(photo, opaque, photo, mask)
    assert perfect["psnr"] == float("inf") and perfect["ssim"] == pytest.approx(1.0) and s["ssim"] < 0.95


def test_a_render_that_misses_part_of_the_person_is_told_from_a_wrong_texture():
    """A render exact where it reaches, and white over the lower half of the person it misses
    (a photo fitted too small): the mask's PSNR falls, the covered part's does not."""
    photo = np.random.default_rng(1).uniform(0.2, 0.8, (48, 32, 3)).astype(np.float32)
    mask = np.zeros((48, 32), bool)
    mask[8:40, 8:24] = True
    opacity = np.zeros((48, 32))
    opacity[:24] = 1.0  # the render reaches the upper half of the person only
    pred = np.where(opacity[..., None] > 0.5, photo, 1.0).astype(np.float32)
    s = masked_scores(pred, opacity, photo, mask)
    assert s["coverage"] == pytest.approx(0.5) and s["psnr_covered"] == float("inf") and s["psnr"] < 10
    wrong = masked_scores(np.where(opacity[..., None] > 0.5, photo + 0.1, 1.0), opacity, photo, mask)
    assert wrong["psnr_covered"] == pytest.approx(20.0, abs=1e-3) and wrong["coverage"] == pytest.approx(0.5)
    nothing = masked_scores(pred, np.zeros((48, 32)), photo, mask)
    assert nothing["coverage"] == 0.0 and math.isnan(nothing["psnr_covered"])


def test_a_render_spilling_past_the_person_pays_in_the_union_only():
    """A render exact on the person and drawn over the background around it as well: the mask's
    PSNR cannot see the spill; the union's, over the photo itself, and the mask IoU do."""
    photo = np.random.default_rng(2).uniform(0.2, 0.8, (48, 32, 3)).astype(np.float32)
    mask = np.zeros((48, 32), bool)
    mask[8:40, 8:24] = True
    tight = masked_scores(np.where(mask[..., None], photo, 1.0), mask.astype(float), photo, mask)
    assert tight["psnr_union"] == float("inf") and tight["mask_iou"] == 1.0
    wide = np.zeros((48, 32), bool)
    wide[6:42, 6:26] = True  # two pixels of spill all round, painted grey
    pred = np.where(mask[..., None], photo, np.where(wide[..., None], 0.5, 1.0)).astype(np.float32)
    s = masked_scores(pred, wide.astype(float), photo, mask)
    assert s["psnr"] == float("inf")  # the mask alone rewards the spill
    assert s["psnr_union"] < 25 and s["mask_iou"] == pytest.approx(mask.sum() / wide.sum())


def test_a_held_out_photo_gets_its_own_light_and_white_balance_before_the_match():
    """The photo is the render under another gain and a key light from the camera's left on a
    ball's normals: matched, the render meets it; a render that is wrong in texture stays wrong."""
    rng = np.random.default_rng(3)
    H = W = 48
    y, x = np.mgrid[:H, :W]
    u, v = (x - W / 2 + 0.5) / 20, (y - H / 2 + 0.5) / 20
    mask = u ** 2 + v ** 2 < 1
    normal = np.where(mask[..., None], np.stack([u, v, -np.sqrt(np.clip(1 - u ** 2 - v ** 2, 0, 1))], -1), 0).astype(np.float32)
    albedo = rng.uniform(0.3, 0.7, (H, W, 3)).astype(np.float32)
    pred = np.where(mask[..., None], albedo, 1.0).astype(np.float32)
    light = np.array([-0.6, -0.3, -0.74]) / np.linalg.norm([-0.6, -0.3, -0.74])
    lam = np.clip(normal @ light, 0, None)
    shade = 1 + 0.5 * (lam - lam[mask].mean())
    photo = np.where(mask[..., None], albedo * shade[..., None] * np.array([1.1, 1.0, 0.9]), 1.0).astype(np.float32)
    raw = psnr(pred, photo, mask=mask)
    matched = psnr(matched_render(pred, mask.astype(float), photo, mask, normal), photo, mask=mask)
    assert raw < 25 and matched > raw + 10, (raw, matched)  # measured 20.5 and 33.7 dB
    wrong = np.where(mask[..., None], rng.uniform(0.3, 0.7, (H, W, 3)), 1.0).astype(np.float32)
    assert psnr(matched_render(wrong, mask.astype(float), photo, mask, normal), photo, mask=mask) < 20  # measured 15.5 dB


def test_the_surface_no_trained_photo_saw_is_scored_apart():
    """Trained photos saw the body's front only: seen from the back, nearly all of it is unseen;
    seen from the front, nearly none. The unseen pixels get their own PSNR."""
    from pfavatar.body.config import build_body

    body = build_body()
    v, f = body.vertices.numpy(), body.faces.numpy()
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    front = n[:, 2] > 0
    centre = tuple(v.mean(0))
    shown = {}
    for yaw in (0.0, 180.0):
        cam = Camera.orbit(yaw, 0.0, 2.4, 50.0, 48, 64, target=centre)
        shown[yaw] = body_pixels(body, Pose.from_json({}, body.joint_names), cam, front)[0]
    person = body_pixels(body, Pose.from_json({}, body.joint_names), cam, np.zeros(len(f), bool))[0]
    assert person.sum() > 200
    assert shown[180.0].sum() > 0.9 * person.sum() and shown[0.0].sum() < 0.1 * person.sum()
    photo = np.full((64, 48, 3), 0.5, np.float32)
    pred = np.where(shown[180.0][..., None], photo + 0.1, photo).astype(np.float32)  # right where seen, 0.1 off where invented
    s = masked_scores(pred, np.ones((64, 48)), photo, person, unseen=shown[180.0])
    assert s["unseen"] > 0.9 and s["psnr_unseen"] == pytest.approx(20.0, abs=1e-3)
    assert masked_scores(photo, np.ones((64, 48)), photo, person)["unseen"] == 0.0
