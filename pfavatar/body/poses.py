"""Body poses for every model: joint limits, random plausible poses, a walk cycle.

Rotations are written per semantic joint (`pfavatar.body.model.SEMANTIC_JOINTS`) relative
to the canonical A-pose, as Euler angles about the world axes X (the body's left), Y (up)
and Z (front), in degrees. Signs, for the LEFT side (the right side mirrors y and z):
x < 0 swings a limb forward (and bends the spine back), x > 0 backward (spine forward);
shoulder z > 0 raises the arm, z < 0 lowers it toward the body; hip z > 0 spreads the leg.
Elbows and knees are hinges: one flexion angle about an axis computed from the canonical
limb (the forearm folds forward, the shin backward).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from pfavatar.body import kinematics as kin
from pfavatar.body.model import Body, Pose
from pfavatar.body.world import FRONT

# Left-side / central limits: joint -> ((x_lo, x_hi), (y_lo, y_hi), (z_lo, z_hi)) in degrees.
BALL_LIMITS = {
    "pelvis": ((-5, 10), (-15, 15), (-4, 4)),
    "spine1": ((-5, 12), (-10, 10), (-5, 5)),
    "spine2": ((-5, 12), (-10, 10), (-5, 5)),
    "spine3": ((-5, 10), (-10, 10), (-5, 5)),
    "neck": ((-10, 15), (-20, 20), (-8, 8)),
    "head": ((-12, 15), (-25, 25), (-10, 10)),
    "l_collar": ((-5, 5), (-5, 5), (-5, 10)),
    "l_shoulder": ((-70, 35), (-30, 30), (-40, 45)),
    "l_wrist": ((-30, 30), (-30, 30), (-30, 30)),
    "l_hip": ((-60, 15), (-20, 20), (-8, 25)),
    "l_ankle": ((-20, 20), (-10, 10), (-8, 8)),
}
HINGE_LIMITS = {"l_elbow": (0, 125), "l_knee": (0, 100)}


def mirrored_name(name: str) -> str:
    """The joint's mirror image: l_x <-> r_x; central joints are their own."""
    return {"l_": "r_", "r_": "l_"}.get(name[:2], name[:2]) + name[2:]


def euler_to_rotvec(x_deg: float, y_deg: float, z_deg: float) -> np.ndarray:
    """Rotation Rz @ Ry @ Rx (world axes, degrees) as axis-angle."""
    rx, ry, rz = (kin.rotvec_to_matrix(torch.tensor(v, dtype=torch.float64)) for v in (
        [math.radians(x_deg), 0, 0], [0, math.radians(y_deg), 0], [0, 0, math.radians(z_deg)]))
    return kin.matrix_to_rotvec(rz @ ry @ rx).numpy()


def hinge_axis(body: Body, joint: str) -> np.ndarray:
    """Flexion axis of an elbow or knee from the canonical limb direction."""
    side = joint[0]
    child = f"{side}_wrist" if joint.endswith("elbow") else f"{side}_ankle"
    d = (body.joints[body.joint_index(child)] - body.joints[body.joint_index(joint)]).numpy().astype(np.float64)
    d /= np.linalg.norm(d)
    fold = FRONT if joint.endswith("elbow") else -FRONT
    axis = np.cross(d, fold)
    return axis / np.linalg.norm(axis)


def pose_from_angles(body: Body, angles: dict[str, tuple[float, float, float] | float], ground: bool = True) -> Pose:
    """A `Pose` from {joint: (x, y, z) degrees} for ball joints and {joint: flexion degrees} for
    elbows/knees, left and right named explicitly. `ground` lifts the lowest vertex to y = 0."""
    rot = {}
    for name, a in angles.items():
        if name.endswith("elbow") or name.endswith("knee"):
            rot[name] = hinge_axis(body, name) * math.radians(float(a))
        else:
            rot[name] = euler_to_rotvec(*a)
    pose = body.make_pose(rot)
    if ground:
        pose.translation[1] = -body.pose(pose).vertices[:, 1].min()
    return pose


@dataclass(frozen=True)
class PoseSampling:
    """How wide random poses range: a fraction of each joint limit (1 = the full limits)."""

    scale: float = 1.0  # fraction of every joint's range used
    arms_down: float = 0.0  # 0..1: bias the shoulders' z toward the body (OOTD photos: arms mostly down)
    keep_probability: float = 0.2  # chance a joint stays at its canonical angle


def random_angles(rng: np.random.Generator, sampling: PoseSampling = PoseSampling()) -> dict:
    """Random joint angles within the limits (see the module docstring for the signs)."""
    out: dict = {}
    for name, lim in BALL_LIMITS.items():
        for side_name in dict.fromkeys((name, mirrored_name(name))):
            if rng.random() < sampling.keep_probability:
                continue
            vals = []
            for axis, (lo, hi) in enumerate(lim):
                if side_name.endswith("shoulder") and axis == 2 and sampling.arms_down > 0:
                    hi = hi - sampling.arms_down * (hi - lo) * 0.8
                v = rng.uniform(lo, hi) * sampling.scale
                if side_name != name and axis > 0:
                    v = -v
                vals.append(v)
            out[side_name] = tuple(vals)
    for name, (lo, hi) in HINGE_LIMITS.items():
        for side_name in (name, mirrored_name(name)):
            if rng.random() >= sampling.keep_probability:
                out[side_name] = rng.uniform(lo, hi) * sampling.scale
    return out


def random_pose(body: Body, rng: np.random.Generator, sampling: PoseSampling = PoseSampling(), ground: bool = True) -> Pose:
    return pose_from_angles(body, random_angles(rng, sampling), ground=ground)


def walk_angles(phase: float, stride_deg: float = 25.0) -> dict:
    """A forward-kinematic walk cycle at `phase` in [0, 1): legs swing opposite to the arms,
    the knee of the swinging leg folds, pelvis and chest counter-rotate."""
    s, c = math.sin(2 * math.pi * phase), math.cos(2 * math.pi * phase)
    return {
        "l_hip": (-stride_deg * s, 0.0, 2.0), "r_hip": (stride_deg * s, 0.0, -2.0),
        "l_knee": 6.0 + 40.0 * max(0.0, c), "r_knee": 6.0 + 40.0 * max(0.0, -c),
        "l_shoulder": (0.8 * stride_deg * s, 0.0, -35.0), "r_shoulder": (-0.8 * stride_deg * s, 0.0, 35.0),
        "l_elbow": 15.0 + 10.0 * max(0.0, -s), "r_elbow": 15.0 + 10.0 * max(0.0, s),
        "pelvis": (0.0, 5.0 * s, 0.0), "spine3": (3.0, -7.0 * s, 0.0),
    }


def walk_pose(body: Body, phase: float, stride_deg: float = 25.0) -> Pose:
    return pose_from_angles(body, walk_angles(phase, stride_deg))
