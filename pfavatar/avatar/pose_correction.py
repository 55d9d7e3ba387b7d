"""Per-photo corrections of the fitted body poses, learned by BoothAvatar through the album term.

A photo's fitted pose is some degrees off per joint (keypoints and a silhouette pin a pose only
so far); once the avatar has colours, the photo's own pixels say more. Each used photo gets a
correction `delta` of its fitted joints' rotations (the rig of `pfavatar.body.fit_rig`: the pose
becomes `theta + delta`), held to the fit by a prior. Its effect on a point of the posed body is
each kept joint's world-space motion `C_s = G_s(theta + delta) G_s(theta)^-1`, blended with the
skinning weights of the point's nearest posed triangle (constants, taken at the fitted pose):
`y' = (sum_s W_s C_s) y`. Surface points go forward by that blend; photo rays, which sample the
refined pose's world, go back by its inverse before the fitted pose's inverse skinning. Exact at
`delta = 0` and to first order in `delta`: the fitted pose's ray bands (`max_distance` around the
posed body) still bound where rays are sampled, so a correction is a few centimetres at the hand,
not a new pose.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from pfavatar.body.fit_rig import FIT_JOINTS, FitRig
from pfavatar.body.model import Body, Pose


class PoseCorrections(nn.Module):
    """Joint-rotation corrections of `len(poses)` photos' fitted poses (zero at the start); the
    blends run on the host, where the photos' rays are drawn (differentiable across the copy)."""

    def __init__(self, body: Body, poses: list[Pose]):
        super().__init__()
        self.rig = FitRig(None, body, [], 0.05, np.arange(len(body.vertices)))
        self.weights = self.rig.A_v.float()  # (V, S): each vertex's skinning weights over the rig's joints
        self.faces = body.faces.long()
        self.joint_names = body.joint_names
        self.poses = poses
        self.base = torch.stack([self.rig.params_of(p) for p in poses]).reshape(len(poses), FitRig.num_params)
        self.base_inverse = torch.linalg.inv(self.rig.joint_transforms(self.base))  # (n, S, 4, 4)
        self.delta = nn.Parameter(torch.zeros(len(poses), FitRig.num_params))

    def _params(self, i: int) -> torch.Tensor:
        return self.base[i] + self.delta[i].cpu().double()

    def _blend(self, i: int, face: np.ndarray, bary: np.ndarray) -> torch.Tensor:
        """(N, 3, 4) blended joint motions of photo i at points given by their posed triangle and
        barycentrics; the identity where `face` is -1 (no triangle near)."""
        motion = (self.rig.joint_transforms(self._params(i)[None])[0] @ self.base_inverse[i])[:, :3].float()
        f = torch.as_tensor(np.asarray(face), dtype=torch.long)
        w = (torch.as_tensor(np.asarray(bary), dtype=torch.float32)[..., None] * self.weights[self.faces[f.clamp(min=0)]]).sum(1)
        blend = torch.einsum("ns,sij->nij", w, motion)
        eye = torch.eye(3, 4)
        return torch.where((f >= 0)[:, None, None], blend, eye)

    def forward_points(self, i: int, points: torch.Tensor, face: np.ndarray, bary: np.ndarray) -> torch.Tensor:
        """Fitted-pose posed points (N, 3) -> where photo i's refined pose puts them."""
        B = self._blend(i, face, bary)
        return (B[:, :, :3] @ points[..., None])[..., 0] + B[:, :, 3]

    def backward_points(self, i: int, points: torch.Tensor, face: np.ndarray, bary: np.ndarray) -> torch.Tensor:
        """Points of photo i's refined pose (N, 3) -> the fitted pose's points they correspond to."""
        B = self._blend(i, face, bary)
        return torch.linalg.solve(B[:, :, :3], (points - B[:, :, 3])[..., None])[..., 0]

    def prior(self) -> torch.Tensor:
        """Squared corrections (rad^2), summed over joints, mean over photos."""
        return self.delta.square().sum(1).mean()

    @torch.no_grad()
    def refined(self, i: int) -> tuple[Pose, float]:
        """Photo i's refined pose and its largest joint correction (degrees)."""
        pose = self.poses[i]
        rot = pose.rotvecs.clone()
        idx = torch.tensor([self.rig.body.joint_index(n) for n in FIT_JOINTS])
        rot[idx] = self._params(i).view(-1, 3).float()
        change = float(self.delta[i].detach().cpu().view(-1, 3).norm(dim=1).max())
        return Pose(rot, pose.translation.clone()), math.degrees(change)
