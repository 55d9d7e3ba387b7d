"""What BoothAvatar learns per album photo beside the canonical field: its colour, camera and pose.

Album photos are taken under different lights and white balances, while the avatar has one
colour: each photo gets a small colour transform (per-channel gain + bias, or a 3x3 matrix +
bias), applied to the rendered colour before it is compared with that photo, and held to the
identity by a prior; the canonical avatar renders with the identity. A key light falls across
the body differently in every photo (a surface facing it is lit, one turned away is not), which
a transform of the whole photo cannot undo: with `light`, each photo's rendered colour is also
shaded by its own Lambert light on the fitted body's normals, relative to that light's mean over
the photo's body, so the shading moves brightness within the photo but not its average (the
transform's job); the avatar keeps the colour under the photos' mean light. The fitted camera of a
photo is a few degrees off (a silhouette and keypoints pin a pose only so far); each photo gets
a rigid correction (axis-angle rotation about the posed body's centre, and a translation), held
to the fit by a prior. The correction moves the world the photo's camera sees: its refined
camera is `w2c @ D` with `D x = R (x - c) + c + t`, so the photo's rays sample the posed body at
`D^-1` of their uncorrected points, and a posed surface point y projects at `w2c D y`. The
fitted body pose gets a correction of its joint rotations too (`pfavatar.avatar.pose_correction`),
applied before the camera's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch
from torch import nn

from pfavatar.avatar.pose_correction import PoseCorrections
from pfavatar.body.camera import Camera
from pfavatar.body.model import Body, Pose
from pfavatar.config import NonNegative, Positive


@dataclass(frozen=True)
class AppearanceConfig:
    """Per-photo colour transform of the rendered colour (the canonical avatar renders with the identity)."""

    mode: Literal["off", "gain_bias", "affine"] = "gain_bias"  # off | gain_bias (per-channel gain + bias) | affine (3x3 matrix + bias)
    weight: NonNegative = 1.0  # weight of the prior toward the identity (squared deviation of matrix and bias, mean over photos)
    lr: Positive = 0.005  # Adam learning rate of the transforms
    light: bool = True  # each photo's key light as well: the rendered colour times 1 + s (max(0, n.l) - its mean over the photo's body), n the fitted body's normal, l and s >= 0 learned per photo (s from 0)
    light_lr: Positive = 0.02  # Adam learning rate of the lights' directions and strengths


@dataclass(frozen=True)
class RefineConfig:
    """Per-photo rigid camera and body-pose corrections, trained through the photometric and surface-colour terms."""

    enabled: bool = False  # refine each used photo's camera during BoothAvatar
    pose: bool = False  # refine each used photo's body pose (its fitted joints' rotations) during BoothAvatar
    pose_lr: Positive = 0.002  # Adam learning rate of the joint corrections (radians per step)
    pose_weight: NonNegative = 1.0  # prior weight on the squared joint corrections (rad^2, summed over joints), mean over photos
    lr: Positive = 0.001  # Adam learning rate (radians and metres per step)
    rotation_weight: NonNegative = 10.0  # prior weight on the squared rotation (rad^2), mean over photos
    translation_weight: NonNegative = 100.0  # prior weight on the squared translation (m^2), mean over photos


def axis_angle_matrix(r: torch.Tensor) -> torch.Tensor:
    """(..., 3) axis-angle -> (..., 3, 3) rotation; the matrix exponential is smooth at zero (Rodrigues is not)."""
    zero = torch.zeros_like(r[..., 0])
    skew = torch.stack([zero, -r[..., 2], r[..., 1], r[..., 2], zero, -r[..., 0], -r[..., 1], r[..., 0], zero], -1)
    return torch.linalg.matrix_exp(skew.reshape(*r.shape[:-1], 3, 3))


class PhotoParams(nn.Module):
    """Colour transforms, rigid camera and pose corrections of `n` photos (identity at the start)."""

    def __init__(self, n: int, centres: np.ndarray, appearance: AppearanceConfig, refine: RefineConfig,
                 body: Body | None = None, poses: list[Pose] | None = None, normals: np.ndarray | None = None):
        """`centres` (n, 3): each photo's posed body centre, the pivot of its rotation correction;
        `body` and the photos' fitted `poses`: needed to refine the poses; `normals` (n, K, 3):
        a sample of the body normals each photo shows, in its camera's axes (needed for `light`:
        each light's mean over the photo's body)."""
        super().__init__()
        self.appearance, self.refine = appearance, refine
        self.register_buffer("centres", torch.as_tensor(np.asarray(centres, np.float32).reshape(n, 3)))
        if appearance.light:
            if normals is None or len(normals) != n:
                raise ValueError("the photos' lights need a sample of each photo's body normals")
            self.register_buffer("normal_sample", torch.as_tensor(np.asarray(normals, np.float32)))
            # from the camera's side and above (camera axes: x right, y down, z forward), where a
            # photo's key light usually stands; the strength starts at 0 (unlit) and is held at or
            # above it, as a light only adds: a photo whose first steps ask for a negative one
            # (a light from the opposite side, upside down) stays unlit
            self.light_direction = nn.Parameter(torch.tensor([0.0, -0.5, -1.0]).repeat(n, 1))
            self.light_raw = nn.Parameter(torch.zeros(n))
        if appearance.mode == "affine":
            self.colour_matrix = nn.Parameter(torch.eye(3).repeat(n, 1, 1))
        elif appearance.mode == "gain_bias":
            self.colour_gain = nn.Parameter(torch.ones(n, 3))
        if appearance.mode != "off":
            self.colour_bias = nn.Parameter(torch.zeros(n, 3))
        if refine.enabled:
            self.rotation = nn.Parameter(torch.zeros(n, 3))
            self.translation = nn.Parameter(torch.zeros(n, 3))
        if refine.pose:
            if body is None or poses is None or len(poses) != n:
                raise ValueError("refining the poses needs the body and every photo's fitted pose")
            self.poses = PoseCorrections(body, poses)

    def param_groups(self) -> list[dict]:
        """Adam groups, each with its own fixed rate (`fixed_lr`: the field's schedule leaves them alone)."""
        groups = []
        colour = [p for name, p in self.named_parameters() if name.startswith("colour_")]
        if colour:
            groups.append({"params": colour, "lr": self.appearance.lr, "fixed_lr": self.appearance.lr})
        if self.appearance.light:
            lr = self.appearance.light_lr
            groups.append({"params": [self.light_direction, self.light_raw], "lr": lr, "fixed_lr": lr})
        if self.refine.enabled:
            groups.append({"params": [self.rotation, self.translation], "lr": self.refine.lr, "fixed_lr": self.refine.lr})
        if self.refine.pose:
            groups.append({"params": [self.poses.delta], "lr": self.refine.pose_lr, "fixed_lr": self.refine.pose_lr})
        return groups

    # ---- colour ----
    def colour_matrices(self) -> torch.Tensor:
        """(n, 3, 3) colour matrices (the identity when off)."""
        if self.appearance.mode == "affine":
            return self.colour_matrix
        if self.appearance.mode == "gain_bias":
            return torch.diag_embed(self.colour_gain)
        return torch.eye(3, device=self.centres.device).expand(len(self.centres), 3, 3)

    def shading(self, photo: torch.Tensor, normal: torch.Tensor) -> torch.Tensor:
        """(N,) photo `photo` (N,)'s light on body normals `normal` (N, 3, camera axes; 0 where a
        pixel shows no body, which gets the mean): 1 + s (max(0, n.l) - the mean over its body)."""
        light = nn.functional.normalize(self.light_direction, dim=1)
        mean = (self.normal_sample @ light[:, :, None])[..., 0].clamp(min=0).mean(1)
        lam = (normal * light[photo]).sum(-1).clamp(min=0)
        lam = torch.where(normal.abs().sum(-1) > 0, lam, mean[photo])
        return (1 + self.light_strength()[photo] * (lam - mean[photo])).clamp(min=0.1)

    def light_strength(self) -> torch.Tensor:
        """(n,) each photo's light strength s >= 0."""
        return self.light_raw.clamp(min=0)

    def lights(self) -> list[dict]:
        """Each photo's learned light: direction (unit, camera axes) and strength."""
        light = nn.functional.normalize(self.light_direction.detach(), dim=1)
        strength = self.light_strength().detach()
        return [{"direction": light[i].tolist(), "strength": float(strength[i])} for i in range(len(light))]

    def colour(self, photo: torch.Tensor, rgb: torch.Tensor, alpha: torch.Tensor | None = None,
               normal: torch.Tensor | None = None) -> torch.Tensor:
        """Photo `photo` (N,) int's transform of colours (N, 3); premultiplied colours pass their
        `alpha` (N,), so the bias is added only where there is something; with `light`, the colours
        are first shaded by the photo's light on the body normals they show (`normal` (N, 3))."""
        if self.appearance.light and normal is not None:
            rgb = rgb * self.shading(photo, normal.to(rgb))[:, None]
        if self.appearance.mode == "off":
            return rgb
        M = self.colour_matrices()[photo]
        b = self.colour_bias[photo]
        return (M @ rgb[..., None])[..., 0] + (b if alpha is None else alpha[:, None] * b)

    def colour_prior(self) -> torch.Tensor:
        if self.appearance.mode == "off":
            return self.centres.new_zeros(())
        eye = torch.eye(3, device=self.centres.device)
        return ((self.colour_matrices() - eye).square().sum((1, 2)) + self.colour_bias.square().sum(1)).mean()

    # ---- camera ----
    def rigid(self, i: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Photo i's (R (3, 3), t (3,), c (3,)) of `D x = R (x - c) + c + t`, on the host where the
        photos' rays are drawn (differentiable across the copy)."""
        return tuple(x.cpu() for x in (axis_angle_matrix(self.rotation[i]), self.translation[i], self.centres[i]))

    def warp(self, i: int):
        """Photo i's uncorrected world points (N, 3) torch -> the posed points its refined camera sees
        there (`D^-1`, differentiable in the correction), or None when refinement is off."""
        if not self.refine.enabled:
            return None
        R, t, c = self.rigid(i)
        return lambda q: (q - c - t) @ R + c

    def pose_warp(self, i: int):
        """Photo i's points of its refined pose (N, 3) torch, with their nearest posed triangle and
        barycentrics -> the fitted pose's points (differentiable in the correction), or None when
        pose refinement is off."""
        if not self.refine.pose:
            return None
        return lambda q, face, bary: self.poses.backward_points(i, q, face, bary)

    def refined_surface(self, i: int, points: torch.Tensor, face: np.ndarray, bary: np.ndarray) -> torch.Tensor:
        """Fitted-pose posed surface points (N, 3) (their triangle and barycentrics) -> where photo i's refined pose puts them."""
        return self.poses.forward_points(i, points, face, bary) if self.refine.pose else points

    def project(self, i: int, camera: Camera, points: torch.Tensor) -> torch.Tensor:
        """Pixel coordinates (N, 2) of posed points (N, 3) through photo i's refined camera."""
        moved = points
        if self.refine.enabled:
            R, t, c = self.rigid(i)
            moved = (points - c) @ R.T + c + t
        w2c = camera.w2c.to(points)
        cam = moved @ w2c[:3, :3].T + w2c[:3, 3]
        uv = cam @ camera.K.to(points).T
        return uv[:, :2] / uv[:, 2:].clamp(min=1e-6)

    def camera_prior(self) -> torch.Tensor:
        if not self.refine.enabled:
            return self.centres.new_zeros(())
        return (self.refine.rotation_weight * self.rotation.square().sum(1)
                + self.refine.translation_weight * self.translation.square().sum(1)).mean()

    def pose_prior(self) -> torch.Tensor:
        if not self.refine.pose:
            return self.centres.new_zeros(())
        return self.refine.pose_weight * self.poses.prior().to(self.centres.device)

    @torch.no_grad()
    def refined_w2c(self, i: int, camera: Camera) -> tuple[torch.Tensor, dict]:
        """Photo i's refined world-to-camera matrix (4, 4) (intrinsics unchanged) and its change:
        {"rotation_deg", "translation_cm" (of the body centre)}."""
        R, t, c = (x.detach().double().cpu() for x in self.rigid(i))
        D = torch.eye(4, dtype=torch.float64)
        D[:3, :3], D[:3, 3] = R, c + t - R @ c
        change = {"rotation_deg": math.degrees(float(torch.linalg.norm(self.rotation[i]))),
                  "translation_cm": 100.0 * float(torch.linalg.norm(t))}
        return (camera.w2c.double() @ D).to(camera.w2c.dtype), change
