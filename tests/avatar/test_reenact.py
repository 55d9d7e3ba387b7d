"""Reenactment: smoothing, held frames, and the per-frame fit on a walk's true keypoints."""

import numpy as np
import pytest

from pfavatar.avatar.reenact import OneEuroConfig, ReenactConfig, accuracy, hold_missing, jitter, one_euro, track
from pfavatar.body.anny_model import AnnyModel
from pfavatar.body.camera import Camera
from pfavatar.body.fit import FitConfig
from pfavatar.body.poses import walk_pose
from pfavatar.body.skeleton import project_keypoints
from pfavatar.errors import InputError


def test_one_euro_removes_jitter_and_follows_the_signal():
    rng = np.random.default_rng(0)
    t = np.arange(120)
    clean = np.stack([np.sin(t / 15.0), 0.5 * np.cos(t / 9.0)], 1)
    noisy = clean + rng.normal(0, 0.03, clean.shape)
    out = one_euro(noisy, OneEuroConfig())
    acc = lambda x: np.abs(np.diff(x, 2, axis=0)).mean()  # noqa: E731
    assert acc(out) < 0.5 * acc(noisy)
    assert np.abs(out[20:] - clean[20:]).mean() < 0.1  # lag stays small


def test_frames_without_a_person_are_held():
    assert hold_missing([None, 1, None, None, 2, None]) == [1, 1, 1, 1, 2, 2]
    with pytest.raises(InputError, match="no person"):
        hold_missing([None, None])


def test_track_follows_a_walk_from_its_keypoints(body):
    cam = Camera.orbit(40.0, 3.0, 4.0, 40.0, 256, 256, target=(0.0, 0.85, 0.0))
    truth = [walk_pose(body, phase) for phase in np.linspace(0, 0.6, 6)]
    kps = [project_keypoints(body, cam, body.pose(p)).body for p in truth]
    kps[2] = None  # nobody found in this frame
    cfg = ReenactConfig(fit=FitConfig(fit_shape=False, refine_rounds=0, global_iters=40, pose_iters=80, yaw_starts=2))
    tr = track(body, AnnyModel(), kps, 256, 256, cfg)
    assert tr.detected == [True, True, False, True, True, True]
    assert tr.raw[2] is tr.raw[1]  # held
    acc = accuracy(body, tr, body, truth, cam)
    assert acc["raw_joint_error"] < 0.08 and acc["smooth_joint_error"] < 0.12, acc
    assert acc["smooth_jitter"] <= acc["raw_jitter"] + 1e-9
    assert jitter(np.zeros((2, 3, 3))) == 0.0
