"""The fit's rig pays for poses outside human anatomy, and only for those."""

import math

import numpy as np
import pytest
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


def test_the_twist_prior_prices_the_chest_turned_against_the_pelvis():
    """A stride seen at an angle fits as well by a pelvis turned under a counter-turned chest; the
    twist prior charges that turn, however the spine joints share it, and nothing else."""
    from pfavatar.body.fit import FitConfig, _pose_terms

    rig, body = rig_and_body()
    turn = math.radians(30)
    spread = params_of(body, body.make_pose({n: [0, turn / 3, 0] for n in ("spine1", "spine2", "spine3")}))
    one = params_of(body, body.make_pose({"spine2": [0, turn, 0]}))
    stride = params_of(body, body.make_pose({"l_hip": [math.radians(-25), 0, 0], "r_hip": [math.radians(25), 0, 0]}))
    for p in (spread, one):
        assert float(rig.spine_twist(p)) == pytest.approx(turn, rel=1e-6)
    assert float(rig.spine_twist(stride)) == 0.0
    plain, priced = FitConfig(twist_prior=0.0), FitConfig(twist_prior=0.01)
    extra = _pose_terms(rig, spread, priced) - _pose_terms(rig, spread, plain)
    assert float(extra) == pytest.approx(0.01 * turn**2, rel=1e-6)
    assert float(_pose_terms(rig, stride, priced) - _pose_terms(rig, stride, plain)) == 0.0
