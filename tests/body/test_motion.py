"""Motions: Anny's walk cycle retargeted, BVH and the project's JSON, and clear errors for misfits."""

import json

import numpy as np
import pytest
import torch

from pfavatar.body.motion import Motion
from pfavatar.body.motion_formats import load_amass, load_bvh, load_json_motion, load_motion
from pfavatar.body.walk import anny_walk
from pfavatar.errors import InputError

BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 90 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT LeftUpLeg
  {
    OFFSET 9 -5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftLeg
    {
      OFFSET 0 -42 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT LeftFoot
      {
        OFFSET 0 -40 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {
          OFFSET 0 -5 10
        }
      }
    }
  }
  JOINT %s
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 10 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
0 90 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0
0 90 20 0 0 0 0 0 0 0 60 0 0 0 0 0 0 0
"""


def test_anny_walk_cycle_walks(body):
    m = anny_walk(body, 12.0)
    assert 15 <= len(m.poses) <= 25 and m.fps == 12.0
    posed = [body.pose(p) for p in m.poses]
    root = np.stack([p.translation.numpy() for p in m.poses])
    assert root[-1, 2] - root[0, 2] > 0.5  # forward (+Z), the way the body faces
    la, ra = body.joint_index("l_ankle"), body.joint_index("r_ankle")
    lead = np.array([float(p.joints[la, 2] - p.joints[ra, 2]) for p in posed])
    assert lead.max() > 0.15 and lead.min() < -0.15  # the feet take turns in front
    knee = np.array([float(p.rotvecs[body.joint_index("l_knee")].norm()) for p in m.poses])
    assert np.degrees(knee.max()) > 20 and np.degrees(knee.max()) < 110
    assert all(abs(float(pb.vertices[:, 1].min())) < 1e-4 for pb in posed)  # a foot on the ground in every frame
    longer = m.resampled(24.0, 2 * m.duration)
    assert len(longer.poses) == round(2 * m.duration * 24) and longer.poses[-1].translation[2] > root[-1, 2] + 0.3


def test_bvh_rotations_are_retargeted(body, tmp_path):
    path = tmp_path / "kick.bvh"
    path.write_text(BVH % "Spine")
    m = load_bvh(path, body)
    assert len(m.poses) == 2 and m.fps == pytest.approx(25.0)
    p0, p1 = body.pose(m.poses[0]), body.pose(m.poses[1])
    ankle = body.joint_index("l_ankle")
    # frame 0 is the BVH rest (legs straight down; the canonical legs are 5 degrees apart): the ankle stays close
    assert float((p0.joints[ankle] - body.joints[ankle]).norm()) < 0.1
    # frame 1 bends the knee 60 degrees about X: the ankle swings backward (-Z) and up
    d = (p1.joints[ankle] - p0.joints[ankle]).numpy()
    assert d[2] - (m.poses[1].translation - m.poses[0].translation).numpy()[2] < -0.1 and d[1] > 0.05


def test_a_joint_that_does_not_fit_is_named(body, tmp_path):
    path = tmp_path / "tail.bvh"
    path.write_text(BVH % "Tail")
    with pytest.raises(InputError, match="'Tail'"):
        load_bvh(path, body)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"fps": 30, "frames": [{"rotvecs": {"wing.L": [0, 0, 1]}}]}))
    with pytest.raises(InputError, match="'wing.L'"):
        load_json_motion(bad, body)
    with pytest.raises(InputError, match="smplx"):
        load_amass(tmp_path / "x.npz", body)
    with pytest.raises(InputError, match="unknown motion format"):
        (tmp_path / "m.fbx").write_text("x")
        load_motion(str(tmp_path / "m.fbx"), body)


def test_json_motion_round_trip(body, tmp_path):
    m = anny_walk(body, 6.0)
    path = tmp_path / "walk.json"
    path.write_text(json.dumps(m.to_json(body.joint_names)))
    back = load_json_motion(path, body)
    assert back.fps == 6.0 and len(back.poses) == len(m.poses)
    assert torch.allclose(back.poses[3].rotvecs, m.poses[3].rotvecs, atol=1e-5)
    assert isinstance(back, Motion)
