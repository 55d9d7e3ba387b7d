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
    """(..., 3) axis-angle -> (..., 3, 3) rotation matrices.

    Rodrigues on the unnormalised skew matrix W: R = I + a W + b W^2 with a = sin(t)/t and
    b = (1 - cos t)/t^2 (Taylor series near 0), so the gradient is right at the zero rotation
    (pose fitting starts there)."""
    theta2 = (rotvec * rotvec).sum(-1, keepdim=True)
    small = theta2 < 1e-6
    theta = torch.sqrt(torch.where(small, torch.ones_like(theta2), theta2))
    a = torch.where(small, 1 - theta2 / 6, torch.sin(theta) / theta)[..., None]
    b = torch.where(small, 0.5 - theta2 / 24, (1 - torch.cos(theta)) / torch.where(small, torch.ones_like(theta2), theta2))[..., None]
    x, y, z = rotvec.unbind(-1)
    zero = torch.zeros_like(x)
    W = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).reshape(*rotvec.shape[:-1], 3, 3)
    eye = torch.eye(3, dtype=rotvec.dtype, device=rotvec.device).expand_as(W)
    return eye + a * W + b * (W @ W)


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
