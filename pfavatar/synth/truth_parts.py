"""Fits that take one part of a synthetic album's truth: where the avatar's registration error comes from.

A fitted photo is wrong in two separable ways: its placement (the camera seen from the body's
pelvis: how far, how high, how turned) and its articulation (the joints' rotations). Swapping
one for the truth, photo by photo, and building the avatar from the result tells how many dB
each costs (`bodyfit.source`, the `gt_placement` and `gt_articulation` variants):

- `ground_truth_placement`: the fitted pose, its pelvis put where the true pelvis is in the true
  camera (`w2c = w2c_true T_true T_fit^-1`, T the pelvis' canonical-to-posed transform);
- `ground_truth_articulation`: the true pose, its pelvis put where the fitted pelvis is in the
  fitted camera (`w2c = w2c_fit T_fit T_true^-1`).

Both keep the fit's body (shape), its used photos and its reasons; photos the fit could not fit
stay unfitted. Run them on the true shape (`given: shape`), beside `gt_body` and the oracle. The
parts do not add up: a fitted pose and its camera compensate each other's errors on the photo, so
one part of the truth with the other part fitted lies worse on it than the fit.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import torch

from pfavatar.body.album_fit import AlbumFit
from pfavatar.body.camera import Camera
from pfavatar.body.model import Body, Pose
from pfavatar.synth.generator import photo_pose

PARTS = ("ground_truth_placement", "ground_truth_articulation")


def _pelvis(body: Body, pose: Pose) -> torch.Tensor:
    return body.pose(pose).transforms[body.joint_index("pelvis")].double()


def _moved(camera: Camera, T: torch.Tensor) -> Camera:
    """`camera` looking at the world moved by the rigid (4, 4) `T` (w2c @ T)."""
    return Camera(K=camera.K.clone(), w2c=(camera.w2c.double() @ T).to(camera.w2c.dtype), width=camera.width, height=camera.height)


def with_truth(fit: AlbumFit, album: str | Path, part: str) -> AlbumFit:
    """`fit` with each fitted photo's placement or articulation (`part`, one of PARTS) from the
    synthetic album's truth."""
    if part not in PARTS:
        raise ValueError(f"unknown part of the truth {part!r}; expected one of {PARTS}")
    body = fit.body
    truth = photo_pose(album, body)
    photos = []
    for p in fit.photos:
        if p.pose is None:
            photos.append(p)
            continue
        if p.id not in truth:
            raise ValueError(f"photo {p.id!r} is not in the synthetic album {album}")
        true_pose, true_cam = truth[p.id]
        T_fit, T_true = _pelvis(body, p.pose), _pelvis(body, true_pose)
        if part == "ground_truth_placement":
            photos.append(replace(p, camera=_moved(true_cam.resized(p.camera.width, p.camera.height), T_true @ torch.linalg.inv(T_fit))))
        else:
            photos.append(replace(p, pose=true_pose, camera=_moved(p.camera, T_fit @ torch.linalg.inv(T_true))))
    return replace(fit, photos=photos, source=part)
