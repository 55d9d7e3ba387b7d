"""The fit's rig pays for poses outside human anatomy, and only for those."""

import math

import numpy as np
import torch

from pfavatar.body.anny_model import AnnyModel
from pfavatar.body.fit_rig import FIT_JOINTS, FitRig
from pfavatar.body.poses import PoseSampling, hinge_axis, pose_from_angles, random_angles


def rig_and_body():
    model = AnnyModel()
    body = model.build(model.typical_shape("woman"))
    return FitRig(model, body, [], 0.05, np.arange(50)), body


def params_of(body, pose) -> torch.Tensor:
    return torch.stack([pose.rotvecs[body.joint_index(n)] for n in FIT_JOINTS]).double().reshape(1, -1)


def test_anatomical_poses_are_free_and_backward_elbows_and_forward_knees_are_not():
    rig, body = rig_and_body()
    rng = np.random.default_rng(0)
    for _ in range(5):  # random poses inside the joint ranges, hinged elbows and knees
        p = params_of(body, pose_from_angles(body, random_angles(rng, PoseSampling()), ground=False))
        assert float(rig.limit_excess(p, math.radians(5))) < 1e-6  # 5 degrees: rotation vectors are Euler angles to first order
    for joint, sign in (("l_elbow", -1), ("r_elbow", -1), ("l_knee", -1), ("r_knee", -1)):
        bent = body.make_pose({joint: hinge_axis(body, joint) * sign * math.radians(60)})  # the wrong way
        assert float(rig.limit_excess(params_of(body, bent), math.radians(10))) > 0.1, joint
    twisted = body.make_pose({"spine2": [0, math.radians(60), 0]})  # the chest turned 60 degrees on one vertebra
    assert float(rig.limit_excess(params_of(body, twisted), math.radians(10))) > 0.3
    sideways_elbow = body.make_pose({"l_elbow": [0, 0, 0.8]})  # a hand on the hip: the upper arm's twist, allowed
    assert float(rig.limit_excess(params_of(body, sideways_elbow), math.radians(10))) < 1e-6
