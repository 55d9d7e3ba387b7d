"""Forward kinematics and linear blend skinning in the world frame, model-agnostic (torch).

A pose is one axis-angle rotation per joint, *relative to the canonical pose* and expressed
in world-aligned axes about the joint's canonical head (the SMPL convention with the
canonical A-pose as the rest pose), plus a root translation. So the same numbers mean the
same motion for every body model, and posing is exactly invertible:

    G_root = [I | t] R_about(h_root),   G_c = G_parent(c) R_about(h_c),
    x_posed = sum_k w_k G_k x_canonical,  x_canonical = (sum_k w_k G_k)^-1 x_posed.
"""

from __future__ import annotations

import torch


def rotvec_to_matrix(rotvec: torch.Tensor) -> torch.Tensor:
    """(..., 3) axis-angle -> (..., 3, 3) rotation matrices (Rodrigues, stable near 0)."""
    theta = rotvec.norm(dim=-1, keepdim=True)
    small = theta < 1e-8
    axis = rotvec / torch.where(small, torch.ones_like(theta), theta)
    x, y, z = axis.unbind(-1)
    zero = torch.zeros_like(x)
    K = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).reshape(*rotvec.shape[:-1], 3, 3)
    s = torch.sin(theta)[..., None]
    c = torch.cos(theta)[..., None]
    eye = torch.eye(3, dtype=rotvec.dtype, device=rotvec.device).expand_as(K)
    R = eye + s * K + (1 - c) * (K @ K)
    return torch.where(small[..., None], eye, R)


def matrix_to_rotvec(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotations -> (..., 3) axis-angle (angles in [0, pi))."""
    cos = ((R.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1 + 1e-7, 1 - 1e-7)
    theta = torch.acos(cos)
    w = torch.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    sin = torch.sin(theta)[..., None]
    scale = torch.where(sin.abs() < 1e-6, torch.full_like(sin, 0.5), theta[..., None] / (2 * sin))
    return w * scale


def forward_kinematics(
    rotvecs: torch.Tensor, translation: torch.Tensor, heads: torch.Tensor, parents: list[int]
) -> torch.Tensor:
    """Per-joint 4x4 transforms (canonical -> posed world), batched.

    rotvecs (B, J, 3), translation (B, 3), heads (J, 3) canonical joint heads; parents[0] < 0
    and parents[j] < j. Returns (B, J, 4, 4).
    """
    B, J = rotvecs.shape[:2]
    R = rotvec_to_matrix(rotvecs)
    local = torch.zeros(B, J, 4, 4, dtype=rotvecs.dtype, device=rotvecs.device)
    local[..., :3, :3] = R
    local[..., :3, 3] = heads - (R @ heads[..., None])[..., 0]
    local[..., 3, 3] = 1.0
    local[:, 0, :3, 3] += translation
    out = [local[:, 0]]
    for j in range(1, J):
        out.append(out[parents[j]] @ local[:, j])
    return torch.stack(out, dim=1)


def blend_transforms(transforms: torch.Tensor, indices: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """Per-point skinning transforms sum_k w_k G_k: transforms (B, J, 4, 4), indices/weights (N, K) -> (B, N, 4, 4)."""
    gathered = transforms[:, indices]  # (B, N, K, 4, 4)
    return (gathered * weights[None, :, :, None, None]).sum(dim=2)


def apply_transforms(T: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """(B, N, 4, 4) per-point transforms applied to (B, N, 3) or (N, 3) points -> (B, N, 3)."""
    if points.dim() == 2:
        points = points.expand(T.shape[0], -1, -1)
    return (T[..., :3, :3] @ points[..., None])[..., 0] + T[..., :3, 3]


def invert_transforms(T: torch.Tensor) -> torch.Tensor:
    """Inverse of (..., 4, 4) affine transforms (blended LBS transforms are not rigid)."""
    return torch.linalg.inv(T)
