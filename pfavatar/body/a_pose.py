"""The canonical A-pose from a body model's rest pose: arms `arm_angle_deg` below horizontal, legs
`leg_angle_deg` apart, elbows and knees straight (`pfavatar.body.model.CanonicalPose`)."""

from __future__ import annotations

import numpy as np
import torch

from pfavatar.body import kinematics as kin


def rotation_between(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Smallest rotation (3x3) taking direction a to direction b."""
    a, b = a / a.norm(), b / b.norm()
    axis = torch.linalg.cross(a, b)
    s, c = axis.norm(), torch.dot(a, b)
    if s < 1e-8:
        if c > 0:
            return torch.eye(3)
        perp = torch.linalg.cross(a, torch.tensor([1.0, 0.0, 0.0]))
        if perp.norm() < 1e-6:
            perp = torch.linalg.cross(a, torch.tensor([0.0, 1.0, 0.0]))
        return kin.rotvec_to_matrix(perp / perp.norm() * np.pi)
    return kin.rotvec_to_matrix(axis / s * torch.atan2(s, c))


def a_pose_rotvecs(body, canonical) -> torch.Tensor:
    """Rotations (rest -> canonical) of a `Body` aiming each limb segment along the A-pose direction its
    `CanonicalPose` gives, parents first, so every segment lands exactly where the canonical pose says."""
    a, b = np.radians(canonical.arm_angle_deg), np.radians(canonical.leg_angle_deg)
    arm = {1: torch.tensor([np.cos(a), -np.sin(a), 0.0], dtype=torch.float32)}
    arm[-1] = arm[1] * torch.tensor([-1.0, 1.0, 1.0])
    leg = {1: torch.tensor([np.sin(b), -np.cos(b), 0.0], dtype=torch.float32)}
    leg[-1] = leg[1] * torch.tensor([-1.0, 1.0, 1.0])
    chains = []
    for side, s in (("l", 1), ("r", -1)):
        chains.append((f"{side}_shoulder", f"{side}_elbow", arm[s]))
        chains.append((f"{side}_hip", f"{side}_knee", leg[s]))
        if canonical.straighten:
            chains.append((f"{side}_elbow", f"{side}_wrist", arm[s]))
            chains.append((f"{side}_knee", f"{side}_ankle", leg[s]))
            chains.append((f"{side}_wrist", f"{side}_hand_tip", arm[s]))
    pose = body.zero_pose()
    for joint, child, target in sorted(chains, key=lambda c: body.joint_index(c[0])):
        j, c = body.joint_index(joint), body.joint_index(child)
        if c not in descendants(body.parents, j):
            continue
        G = body.transforms(pose)
        heads = (G[:, :3, :3] @ body.joints[..., None])[..., 0] + G[:, :3, 3]
        Q = rotation_between(heads[c] - heads[j], target)
        Rp = G[body.parents[j], :3, :3] if j > 0 else torch.eye(3)
        Rj = kin.rotvec_to_matrix(pose.rotvecs[j])
        pose.rotvecs[j] = kin.matrix_to_rotvec(Rp.T @ Q @ Rp @ Rj)
    return pose.rotvecs


def descendants(parents: list[int], j: int) -> set[int]:
    """The joints below joint `j` (parents listed before their children)."""
    out = {j}
    for k in range(j + 1, len(parents)):
        if parents[k] in out:
            out.add(k)
    return out - {j}

