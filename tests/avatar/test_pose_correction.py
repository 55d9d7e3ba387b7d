"""Per-photo pose corrections through the album term, against a known field: the body's mesh
prior coloured by a smooth canonical texture, photographed from the front in a true pose while
the album term is given a pose with one shoulder off."""

import math

import numpy as np
import torch

from pfavatar.avatar.album_term import AlbumConfig, AlbumTerm, PhotoEntry
from pfavatar.avatar.photo_params import AppearanceConfig, RefineConfig
from pfavatar.avatar.photo_rays import PhotoSource
from pfavatar.body.camera import Camera
from pfavatar.body.model import Pose
from pfavatar.body.posed_space import PosedSpace
from pfavatar.body.raster import render_mesh
from pfavatar.nerf.field import AvatarField

SIZE = 160
OFF_DEG = 8.0


def texture(x: torch.Tensor) -> torch.Tensor:
    return 0.45 + 0.3 * torch.stack([torch.sin(25 * x[:, 0] + 9 * x[:, 1]), torch.cos(20 * x[:, 1] - 11 * x[:, 2]),
                                     torch.sin(17 * x[:, 2] + 23 * x[:, 0])], -1)


class BodyField:
    """The canonical body's mesh prior (density) with the texture's colours."""

    def __init__(self, body, nerf_cfg):
        self.field = AvatarField(nerf_cfg.field)
        self.field.init_from_mesh(body.vertices.numpy(), body.faces.numpy())

    def __call__(self, x):
        return torch.exp(self.field.prior(x).clamp(max=12.0)) * self.field.inside(x), texture(x)


def shoulder_pose(body, degrees: float) -> Pose:
    """The canonical pose with the left upper arm turned `degrees` about the camera's axis (+Z): in the photo's plane."""
    rot = torch.zeros(body.num_joints, 3)
    rot[body.joint_index("l_shoulder")] = torch.tensor([0.0, 0.0, math.radians(degrees)])
    return Pose(rot, torch.zeros(3))


def term_for(body, given: Pose, truth: Pose, cfg: AlbumConfig) -> tuple[AlbumTerm, Camera]:
    cam = Camera.orbit(0, 0, 2.6, 45, SIZE, SIZE, target=(0.0, 0.85, 0.0))
    colours = texture(body.vertices)
    img = render_mesh(cam, body.pose(truth).vertices, body.faces, vertex_colors=colours, light=None, supersample=2)
    mask = (img.alpha > 0.5).astype(np.float32)
    src = PhotoSource(img.rgb, mask, cam, PosedSpace.of(body, given, 0.05, 0.02), 1)
    return AlbumTerm([PhotoEntry("p0", src, img.rgb, mask, given)], [], cfg, body), cam


SMALL = dict(prior_weight=0.0, rays_per_step=256, photos_per_step=1, samples_per_ray=16, surface_points_per_step=1024,
             holdout=0, appearance=AppearanceConfig(mode="off"))


def test_pose_correction_is_the_identity_at_zero_and_invertible(body, small_nerf):
    cfg = AlbumConfig(**SMALL, refine=RefineConfig(pose=True))
    term, _ = term_for(body, shoulder_pose(body, 20.0), shoulder_pose(body, 20.0), cfg)
    src = term.entries[0].source
    idx = src.person_idx[:64]
    plain = src.rays(idx, 8, torch.Generator().manual_seed(0))
    warped = src.rays(idx, 8, torch.Generator().manual_seed(0), pose=term.params.pose_warp(0))
    assert torch.allclose(plain.points, warped.points, atol=1e-5)
    with torch.no_grad():
        term.params.poses.delta[0, 3 * 7 + 2] = 0.2  # some joint moves
    sample = src.surface(256, torch.Generator().manual_seed(1))
    moved = term.params.refined_surface(0, sample.posed, sample.face, sample.bary)
    assert (moved - sample.posed).norm(dim=1).max() > 0.01
    back = term.params.poses.backward_points(0, moved, sample.face, sample.bary)
    assert torch.allclose(back, sample.posed, atol=1e-4)


def test_pose_refinement_undoes_a_shoulder_the_fit_got_wrong(body, small_nerf):
    """The photo shows the arm 8 degrees from where the fit put it (9 cm at the hand); the
    photometric, silhouette and surface terms bring the arm back (the shoulder, elbow and wrist
    share the correction: one front photo cannot tell them apart), and the rest of the body
    stays put. With l1: under l2 the rest of the body drifted up to 9.6 cm in these 120 steps
    (refinement is off by default and was measured under l1)."""
    cfg = AlbumConfig(**SMALL, colour_loss="l1", refine=RefineConfig(pose=True, pose_lr=0.004, pose_weight=0.01))
    truth, given = shoulder_pose(body, 0.0), shoulder_pose(body, OFF_DEG)
    term, _ = term_for(body, given, truth, cfg)
    field = BodyField(body, small_nerf)
    opt = torch.optim.Adam(term.params.param_groups())
    gen = torch.Generator().manual_seed(0)
    for _ in range(150):
        t = term.loss(field, gen)
        loss = t["photo"] + t["surface"] + 2 * t["silhouette"] + t["pose"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    row = term.photo_params()[0]
    refined = Pose.from_json(row["pose"], body.joint_names)
    true_vertices = body.pose(truth).vertices
    before = (body.pose(given).vertices - true_vertices).norm(dim=1)
    after = (body.pose(refined).vertices - true_vertices).norm(dim=1)
    arm = before > 1e-3
    # the arm's surface, 67 mm off on average, comes back within a third of that; the rest stays within a centimetre or so
    assert float(after[arm].mean()) < float(before[arm].mean()) / 3, (float(before[arm].mean()), float(after[arm].mean()))
    assert float(after[~arm].max()) < 0.015
    assert row["pose_change_deg"] > OFF_DEG / 2
