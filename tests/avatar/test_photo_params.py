"""Per-photo colour transforms, lights and camera corrections, learned through the album term
against a known field: a textured ball posed 1 m to the side, photographed by a 64 px camera."""

import math

import numpy as np
import pytest
import torch
from scipy.spatial import ConvexHull

from pfavatar.avatar.album_term import AlbumConfig, AlbumTerm, PhotoEntry
from pfavatar.avatar.photo_params import AppearanceConfig, RefineConfig, axis_angle_matrix
from pfavatar.avatar.photo_rays import PhotoSource
from pfavatar.body.camera import Camera
from pfavatar.body.posed_space import PosedSpace
from pfavatar.body.raster import rasterize
from pfavatar.evaluate.fit_accuracy import rotation_angle_deg

RADIUS, SHIFT, SIZE = 0.3, np.array([1.0, 0.0, 0.0]), 64
SMALL = dict(prior_weight=0.0, rays_per_step=64, photos_per_step=1, samples_per_ray=16, surface_points_per_step=256)


def texture(x: torch.Tensor) -> torch.Tensor:
    """The field's colour at canonical points: smooth, different per channel, in [0.15, 0.65]."""
    return 0.4 + 0.25 * torch.stack([torch.sin(10 * x[:, 0] + 3 * x[:, 1]), torch.cos(8 * x[:, 1] - 4 * x[:, 2]),
                                     torch.sin(6 * x[:, 2] + 7 * x[:, 0])], -1)


class BallField:
    """A fixed field: the textured ball, opaque inside."""

    def __call__(self, x):
        return torch.where(x.norm(dim=-1) < RADIUS, 400.0, 0.0), texture(x)


def ball_photo(true_cam: Camera, cam: Camera, gain, bias, light=None, colour_fn=texture, name="p0") -> PhotoEntry:
    """One photo of the ball through `true_cam`, coloured `gain * colour_fn + bias`, given to the
    album term with the camera `cam`; `light` (direction in camera axes, strength s): the colour
    shaded first by 1 + s (max(0, n.l) - its mean over the ball's pixels)."""
    v = np.random.default_rng(0).normal(size=(3000, 3))
    canon = RADIUS * v / np.linalg.norm(v, axis=1, keepdims=True)
    faces = ConvexHull(canon).simplices
    a, b, c = (canon[faces[:, k]] for k in range(3))
    outward = (np.cross(b - a, c - a) * (a + b + c)).sum(1) > 0
    faces = np.where(outward[:, None], faces, faces[:, ::-1])  # wound outwards, as a body mesh is (its normals)
    posed = canon + SHIFT
    fwd = np.broadcast_to(np.block([[np.eye(3), SHIFT[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]]), (len(canon), 4, 4)).copy()
    frags = rasterize(true_cam, torch.as_tensor(posed, dtype=torch.float32), torch.as_tensor(faces))
    face = frags.face.reshape(-1)
    hit = face >= 0
    point = (frags.bary.reshape(-1, 3)[hit, :, None] * torch.as_tensor(canon[faces[face[hit].numpy()]], dtype=torch.float32)).sum(1)
    img = torch.ones(SIZE * SIZE, 3)
    colour = colour_fn(point)
    if light is not None:
        n = (point / point.norm(dim=-1, keepdim=True)) @ true_cam.w2c[:3, :3].float().T
        lam = (n @ torch.nn.functional.normalize(torch.tensor(light[0]), dim=0)).clamp(min=0)
        colour = colour * (1 + light[1] * (lam - lam.mean()))[:, None]
    img[hit] = (colour * torch.tensor(gain) + torch.tensor(bias)).clamp(0, 1)
    mask = hit.reshape(SIZE, SIZE).numpy().astype(np.float32)
    src = PhotoSource(img.reshape(SIZE, SIZE, 3).numpy(), mask, cam, PosedSpace(canon, faces, posed, fwd, 0.05, 0.02), 1)
    return PhotoEntry(name, src, img.numpy(), mask)


def ball_term(true_cam: Camera, cam: Camera, gain, bias, cfg: AlbumConfig, light=None) -> AlbumTerm:
    """The album term of one photo of the ball (`ball_photo`)."""
    return AlbumTerm([ball_photo(true_cam, cam, gain, bias, light)], [], cfg)


def train(term: AlbumTerm, steps: int) -> None:
    """Only the photo's parameters learn; the field is the truth."""
    opt = torch.optim.Adam(term.params.param_groups())
    gen = torch.Generator().manual_seed(0)
    field = BallField()
    for _ in range(steps):
        terms = term.loss(field, gen)
        loss = terms["photo"] + terms["surface"] + terms.get("appearance", 0.0) + terms.get("camera", 0.0)
        opt.zero_grad()
        loss.backward()
        opt.step()


def test_colour_transform_recovers_a_known_gain_and_bias():
    """The photo is gain * field colour + bias. The L1 terms' minimum is exact there; what can
    move the estimate is 8-bit quantisation (0.002), the ray samples' 4 cm spacing on the texture
    (the photometric term sees the colour a little inside the surface; the surface term does not) and the weak identity prior: 0.02 on the gain, 0.01 on the bias, is
    several times those and far below the 0.2-0.3 departures from the identity. With l1: under l2
    the photometric term pulls the blue channel to a gain of 1.0 with a bias of +0.04 instead of
    1.15 and -0.04 (likely its edge rays, blended with the random background and seeing the colour
    a little inside the surface, to which a squared error gives more say); l2's surface term alone
    recovers 1.14 and -0.034 (the next test)."""
    gain, bias = (1.3, 0.75, 1.15), (0.05, 0.08, -0.04)
    cam = Camera.orbit(0, 0, 3.0, 40, SIZE, SIZE, target=tuple(SHIFT))
    cfg = AlbumConfig(**SMALL, colour_loss="l1", appearance=AppearanceConfig(mode="gain_bias", weight=0.001, lr=0.01, light=False))
    term = ball_term(cam, cam, gain, bias, cfg)
    train(term, 250)
    assert term.params.colour_gain[0].detach().numpy() == pytest.approx(gain, abs=0.02)
    assert term.params.colour_bias[0].detach().numpy() == pytest.approx(bias, abs=0.01)
    # the canonical avatar knows nothing of it: the field's own colours are what render shows
    assert term.photo_params()[0]["colour_matrix"][0][0] == pytest.approx(gain[0], abs=0.02)


def test_the_default_l2_surface_term_recovers_a_known_gain_and_bias():
    """The default colour loss (l2) through the surface-colour term alone: its targets are the
    photo's colours at exact surface points, so the known transform is its minimum."""
    gain, bias = (1.3, 0.75, 1.15), (0.05, 0.08, -0.04)
    cam = Camera.orbit(0, 0, 3.0, 40, SIZE, SIZE, target=tuple(SHIFT))
    cfg = AlbumConfig(**SMALL, appearance=AppearanceConfig(mode="gain_bias", weight=0.001, lr=0.01, light=False))
    assert cfg.colour_loss == "l2"
    term = ball_term(cam, cam, gain, bias, cfg)
    opt = torch.optim.Adam(term.params.param_groups())
    gen = torch.Generator().manual_seed(0)
    for _ in range(250):
        terms = term.loss(BallField(), gen)
        opt.zero_grad()
        (terms["surface"] + terms["appearance"]).backward()
        opt.step()
    assert term.params.colour_gain[0].detach().numpy() == pytest.approx(gain, abs=0.02)
    assert term.params.colour_bias[0].detach().numpy() == pytest.approx(bias, abs=0.01)


def test_the_light_recovers_a_known_key_light():
    """The photo is the field's colour lit from the camera's left and above (strength 0.6 about the
    light's mean over the ball): the learned light, which starts unlit, finds its direction and
    strength."""
    direction, strength = (-0.6, -0.4, -0.7), 0.6
    cam = Camera.orbit(0, 0, 3.0, 40, SIZE, SIZE, target=tuple(SHIFT))
    cfg = AlbumConfig(**SMALL, appearance=AppearanceConfig(mode="off", light=True))
    term = ball_term(cam, cam, (1, 1, 1), (0, 0, 0), cfg, light=(direction, strength))
    assert term.params.lights()[0]["strength"] == 0.0
    train(term, 200)
    learned = term.photo_params()[0]["light"]
    true = np.asarray(direction) / np.linalg.norm(direction)
    assert math.degrees(math.acos(float(np.clip(np.dot(learned["direction"], true), -1, 1)))) < 5.0, learned  # measured 1
    assert learned["strength"] == pytest.approx(strength, abs=0.05)  # measured 0.614


def test_affine_transform_starts_at_the_identity_and_leaves_the_field_alone():
    cam = Camera.orbit(0, 0, 3.0, 40, SIZE, SIZE, target=tuple(SHIFT))
    term = ball_term(cam, cam, (1, 1, 1), (0, 0, 0), AlbumConfig(appearance=AppearanceConfig(mode="affine")))
    rgb = torch.rand(5, 3)
    assert torch.allclose(term.params.colour(torch.zeros(5, dtype=torch.long), rgb), rgb)
    assert float(term.params.colour_prior().detach()) == 0.0


def test_camera_refinement_undoes_a_rotated_camera():
    """The photo's camera is 4 degrees off around the ball's centre (the silhouette cannot tell:
    only the texture can); refinement brings it back within half of that."""
    true_cam = Camera.orbit(0, 0, 3.0, 40, SIZE, SIZE, target=tuple(SHIFT))
    P = torch.eye(4)
    P[:3, :3] = axis_angle_matrix(torch.tensor([0.0, math.radians(4.0), 0.0]))
    P[:3, 3] = torch.as_tensor(SHIFT, dtype=torch.float32) - P[:3, :3] @ torch.as_tensor(SHIFT, dtype=torch.float32)
    off = Camera(K=true_cam.K.clone(), w2c=true_cam.w2c @ P, width=SIZE, height=SIZE)
    cfg = AlbumConfig(**{**SMALL, "surface_points_per_step": 1024}, appearance=AppearanceConfig(mode="off"),
                      refine=RefineConfig(enabled=True, lr=0.003, rotation_weight=0.01, translation_weight=0.01))
    term = ball_term(true_cam, off, (1, 1, 1), (0, 0, 0), cfg)
    before = rotation_angle_deg(off.w2c[:3, :3].double().numpy(), true_cam.w2c[:3, :3].double().numpy())
    train(term, 120)
    row = term.photo_params()[0]
    after = rotation_angle_deg(np.array(row["w2c"])[:3, :3], true_cam.w2c[:3, :3].double().numpy())
    assert before == pytest.approx(4.0, abs=0.01) and after < before / 2, (before, after, row["rotation_deg"])
    assert row["rotation_deg"] > 2.0


class LearnedBall(torch.nn.Module):
    """The ball's density with a learned colour (random Fourier features, starting grey)."""

    def __init__(self):
        super().__init__()
        self.register_buffer("freq", 4.0 * torch.randn(3, 24, generator=torch.Generator().manual_seed(0)))
        self.out = torch.nn.Linear(48, 3)
        torch.nn.init.zeros_(self.out.weight)
        torch.nn.init.zeros_(self.out.bias)

    def forward(self, x):
        f = x @ self.freq
        return torch.where(x.norm(dim=-1) < RADIUS, 400.0, 0.0), torch.sigmoid(self.out(torch.cat([f.sin(), f.cos()], -1)))


def test_the_field_learns_the_colour_under_the_lights_not_the_lights():
    """Two photos of a ball of one colour, 80 degrees apart, each lit from its own camera's other
    side: field and lights learn together, and the field comes out that one colour (the avatar
    renders without the lights, so a light baked into the field would show on every view)."""
    albedo = torch.tensor([0.55, 0.45, 0.35])
    entries = []
    for k, (azimuth, direction) in enumerate([(0, (-0.6, -0.4, -0.7)), (80, (0.6, -0.4, -0.7))]):
        cam = Camera.orbit(azimuth, 0, 3.0, 40, SIZE, SIZE, target=tuple(SHIFT))
        entries.append(ball_photo(cam, cam, (1, 1, 1), (0, 0, 0), (direction, 0.6), lambda p: albedo.expand(len(p), 3), f"p{k}"))
    cfg = AlbumConfig(**{**SMALL, "photos_per_step": 2, "rays_per_step": 128}, appearance=AppearanceConfig(mode="off", light=True))
    term = AlbumTerm(entries, [], cfg)
    field = LearnedBall()
    opt = torch.optim.Adam([{"params": field.parameters(), "lr": 0.02}, *term.params.param_groups()])
    gen = torch.Generator().manual_seed(0)
    for _ in range(120):
        terms = term.loss(field, gen)
        opt.zero_grad()
        (terms["photo"] + terms["surface"]).backward()
        opt.step()
    lit = float(np.mean([np.abs(e.image[e.mask.reshape(-1) > 0] - albedo.numpy()).mean() for e in entries]))
    with torch.no_grad():
        colour = field(torch.cat([torch.as_tensor(e.source.surface_points) for e in entries]).float())[1]
    assert lit > 0.05, lit  # the photos are lit: measured 0.076 from the ball's colour
    assert float((colour - albedo).abs().mean()) < 0.2 * lit  # measured 0.007 (0.07 with the lights off)
    for row, direction in zip(term.photo_params(), [(-0.6, -0.4, -0.7), (0.6, -0.4, -0.7)]):
        true = np.asarray(direction) / np.linalg.norm(direction)
        assert np.dot(row["light"]["direction"], true) > math.cos(math.radians(10)), row
