"""Helpers of the diffusion tests (import as `from cb_support import ...`): a fake album, trainers."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import torch

from pfavatar.diffusion.controlbooth import ControlBooth, ControlBoothConfig
from pfavatar.diffusion.data import load_album, load_priors
from pfavatar.pose.openpose import draw_skeleton

RES = 32  # training resolution of the tests (tiny VAE: latents 16 x 16)


def _keypoints(rng: np.random.Generator, w: int, h: int) -> np.ndarray:
    """A plausible upright OpenPose-18 layout, jittered."""
    cx = w / 2 + rng.uniform(-8, 8)
    s = h / 140
    base = np.array([
        [0, 18], [0, 30], [-14, 31], [-20, 52], [-22, 72], [14, 31], [20, 52], [22, 72], [-8, 70], [-9, 98],
        [-10, 126], [8, 70], [9, 98], [10, 126], [-3, 15], [3, 15], [-6, 17], [6, 17],
    ], dtype=np.float64)
    xy = base * s + rng.normal(0, 2.0, base.shape)
    xy[:, 0] += cx
    xy[:, 1] += 6
    return np.concatenate([xy, np.ones((18, 1))], axis=1)


def write_album(root: Path, subject: str = "fake", n_photos: int = 4, seed: int = 0) -> Path:
    """A tiny fake prep/<subject>/samples.json album: coloured blob people, masks, pose maps."""
    rng = np.random.default_rng(seed)
    samples = []
    w, h = 48, 64
    for i in range(n_photos + 1):
        kind = "photo" if i < n_photos else "head"
        sid = f"img_{i:04d}" if kind == "photo" else "img_0000_head"
        bg = rng.uniform(0.2, 0.8, 3)
        img = np.ones((h, w, 3)) * bg
        mask = np.zeros((h, w), np.uint8)
        kp = _keypoints(rng, w, h)
        if kind == "head":  # a close-up: a big face disc
            cv2.circle(mask, (w // 2, h // 2), 18, 255, -1)
            kp[:, :2] = (kp[:, :2] - kp[0, :2]) * 4 + [w / 2, h / 2]
        else:
            for a, b in ((1, 8), (1, 11), (2, 4), (5, 7), (8, 10), (11, 13)):
                cv2.line(mask, tuple(int(v) for v in kp[a, :2]), tuple(int(v) for v in kp[b, :2]), 255, 6)
            cv2.circle(mask, tuple(int(v) for v in kp[0, :2]), 6, 255, -1)
        person = mask > 0
        img[person] = [0.9, 0.1, 0.1]  # the subject wears red
        img[person & (np.arange(h)[:, None] > kp[8, 1])] = [0.1, 0.1, 0.8]  # and blue trousers
        u8 = (img * 255).astype(np.uint8)
        kp[~((kp[:, 0] >= 0) & (kp[:, 0] < w) & (kp[:, 1] >= 0) & (kp[:, 1] < h)), 2] = 0
        paths = {k: f"{k}/{subject}/{sid}.png" for k in ("images", "masks", "maps")}
        for k, arr in (("images", cv2.cvtColor(u8, cv2.COLOR_RGB2BGR)), ("masks", mask),
                       ("maps", cv2.cvtColor(draw_skeleton(kp, h, w), cv2.COLOR_RGB2BGR))):
            (root / paths[k]).parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(root / paths[k]), arr)
        kp_path = f"keypoints/{subject}/{sid}.json"
        (root / kp_path).parent.mkdir(parents=True, exist_ok=True)
        (root / kp_path).write_text(json.dumps({"width": w, "height": h, "body": kp.tolist(), "hands": {"left": None, "right": None},
                                                "blazepose": None, "world_landmarks": None}))
        view = "front view, full body" if kind == "photo" else "face close-up"
        samples.append({
            "id": sid, "kind": kind, "source": "img_0000" if kind == "head" else sid, "image": paths["images"],
            "mask": paths["masks"], "rgba": paths["images"], "pose_map": paths["maps"], "keypoints": kp_path,
            "caption": f"a photo of sks woman, {view}", "width": w, "height": h,
        })
    out = root / "prep" / subject / "samples.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"subject": subject, "token": "sks", "class_word": "woman", "samples": samples}))
    return out


def write_pose_folder(folder: Path, n: int = 4, size: int = RES, seed: int = 0) -> Path:
    """A user-style folder of 2D skeleton PNGs + view sidecars (fast: no body model)."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        kp = _keypoints(rng, size, size)
        kp[:, 2] = ((kp[:, 0] >= 0) & (kp[:, 0] < size) & (kp[:, 1] >= 0) & (kp[:, 1] < size)).astype(float)
        cv2.imwrite(str(folder / f"pose_{i:05d}.png"), cv2.cvtColor(draw_skeleton(kp, size, size), cv2.COLOR_RGB2BGR))
        (folder / f"pose_{i:05d}.json").write_text(json.dumps({"view": ("front", "side", "back")[i % 3]}))
    return folder


CFG = ControlBoothConfig(max_steps=4, resolution=RES, checkpoint_every=0, learning_rate=1e-3, text_encoder_lr=1e-3)


def make(backend, album_json, prior_dir, **kw):
    cfg = replace(CFG, **kw)
    album = load_album(album_json, album_json.parents[2], RES, cfg.crop_margin, cfg.background, cfg.use_head_data)
    priors = load_priors(prior_dir, RES) if cfg.lambda_cppl > 0 else None
    return ControlBooth(cfg, backend, album, priors)


def fixed_batch(tr, seed=123):
    g, tr.generator = tr.generator, torch.Generator().manual_seed(seed)
    try:
        return tr.sample_batch()
    finally:
        tr.generator = g


def eval_loss(tr, batches):
    with torch.no_grad():
        return sum(float(tr.losses(b)["rec"]) for b in batches) / len(batches)
