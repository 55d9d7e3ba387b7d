"""Retargeting: a source skeleton's rotations onto a body's, joints matched by name.

Per-joint rotations relative to the source's rest pose are retargeted by aligning each bone's
rest direction with the canonical A-pose's (`retarget_global`); joints are matched by name
(native, semantic or common aliases) and a joint the body does not have is an error naming it.
"""

from __future__ import annotations

import re

import numpy as np
import torch

from pfavatar.body import kinematics as kin
from pfavatar.body.a_pose import rotation_between
from pfavatar.body.model import Body, Pose
from pfavatar.errors import InputError


def orthonormal(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Frame whose first axis is a and second the part of b perpendicular to a."""
    a = a / np.linalg.norm(a)
    b = b - a * (a @ b)
    n = np.linalg.norm(b)
    if n < 1e-9:
        b = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        n = np.linalg.norm(b)
    b = b / n
    return np.stack([a, b, np.cross(a, b)], 1)


def _children(body: Body) -> dict[int, int]:
    """Each joint's main child (the one with the most descendants), for bone directions."""
    size = np.ones(body.num_joints, int)
    for j in range(body.num_joints - 1, 0, -1):
        size[body.parents[j]] += size[j]
    best: dict[int, int] = {}
    for j in range(1, body.num_joints):
        p = body.parents[j]
        if p not in best or size[j] > size[best[p]]:
            best[p] = j
    return best


def retarget_global(body: Body, source_global: dict[str, np.ndarray], source_rest_dirs: dict[str, np.ndarray],
                    translation: np.ndarray) -> Pose:
    """A pose from the source's per-joint GLOBAL rotations relative to its rest pose (world axes).

    Each matched joint's global rotation becomes R = Q C, where C turns the joint's bone
    direction in the canonical A-pose into the source's rest direction; unmatched joints
    follow their parent. Local rotations are then R_parent^T R (the kinematics convention)."""
    children = _children(body)
    glob = [np.eye(3)] * body.num_joints
    rot = np.zeros((body.num_joints, 3))
    for j in range(body.num_joints):
        name = body.joint_names[j]
        parent = glob[body.parents[j]] if j > 0 else np.eye(3)
        if name in source_global:
            C = np.eye(3)
            ours = (body.joints[children[j]] - body.joints[j]).double() if j in children else torch.zeros(3)
            if name in source_rest_dirs and float(ours.norm()) > 1e-6:
                C = rotation_between(ours, torch.as_tensor(source_rest_dirs[name], dtype=torch.float64)).numpy()
            glob[j] = source_global[name] @ C
            rot[j] = kin.matrix_to_rotvec(torch.as_tensor(parent.T @ glob[j])).numpy()
        else:
            glob[j] = parent
    return Pose(torch.as_tensor(rot, dtype=torch.float32), torch.as_tensor(translation, dtype=torch.float32))


# Common skeleton names (Mixamo, CMU BVH, SMPL-X) -> semantic joints.
ALIASES = {
    "hips": "pelvis", "pelvis": "pelvis", "spine": "spine1", "spine1": "spine2", "spine2": "spine3", "spine3": "spine3",
    "chest": "spine2", "neck": "neck", "head": "head",
    "leftshoulder": "l_collar", "leftarm": "l_shoulder", "leftforearm": "l_elbow", "lefthand": "l_wrist",
    "rightshoulder": "r_collar", "rightarm": "r_shoulder", "rightforearm": "r_elbow", "righthand": "r_wrist",
    "leftupleg": "l_hip", "leftleg": "l_knee", "leftfoot": "l_ankle", "rightupleg": "r_hip", "rightleg": "r_knee", "rightfoot": "r_ankle",
    "leftcollar": "l_collar", "rightcollar": "r_collar", "lefthip": "l_hip", "righthip": "r_hip", "leftknee": "l_knee",
    "rightknee": "r_knee", "leftankle": "l_ankle", "rightankle": "r_ankle", "leftelbow": "l_elbow", "rightelbow": "r_elbow",
    "leftwrist": "l_wrist", "rightwrist": "r_wrist",
}
IGNORED = re.compile(r"(end|site|toe|finger|thumb|index|middle|ring|pinky|jaw|eye|nub|top)", re.IGNORECASE)


def match_joint(body: Body, name: str, source: str) -> str | None:
    """The body's native joint name for a source joint; None for joints a body may lack (fingers, toes, eyes);
    any other unknown joint is an error naming it."""
    if name in body._index:
        return name
    key = re.sub(r"[^a-z0-9]", "", name.lower().split(":")[-1])
    semantic = name if name in body.semantic else ALIASES.get(key)
    if semantic is not None:
        return body.joint_names[body.joint_index(semantic)]
    if IGNORED.search(name):
        return None
    raise InputError(f"{source}: joint {name!r} does not fit the {body.name} skeleton (no joint of that name or alias)")
