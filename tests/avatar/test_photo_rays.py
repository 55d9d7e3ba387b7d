import numpy as np
import torch
from scipy.spatial import ConvexHull

from pfavatar.avatar.photo_rays import BACKGROUND, PERSON, PhotoSource, composite_rays
from pfavatar.body.camera import Camera
from pfavatar.body.posed_space import PosedSpace
from pfavatar.body.raster import rasterize


def _sphere(n=3000, r=0.3):
    rng = np.random.default_rng(0)
    v = rng.normal(size=(n, 3))
    v = r * v / np.linalg.norm(v, axis=1, keepdims=True)
    return v, ConvexHull(v).simplices


def _ball_source(size=48):
    """A ball translated by +1 m in x, seen by a camera, with its true disc as the mask."""
    canon, faces = _sphere()
    shift = np.eye(4)
    shift[0, 3] = 1.0
    posed = canon + shift[:3, 3]
    fwd = np.broadcast_to(shift, (len(canon), 4, 4)).copy()
    cam = Camera.orbit(0, 0, 3.0, 40, size, size, target=(1.0, 0, 0))
    pix, _ = cam.project(posed)
    ys, xs = np.mgrid[:size, :size] + 0.5
    c = pix.mean(0)
    rad = np.abs(pix - c).max()
    mask = ((xs - c[0]) ** 2 + (ys - c[1]) ** 2 < rad**2).astype(np.float32)
    img = np.full((size, size, 3), 0.3, np.float32)
    return canon, PhotoSource(img, mask, cam, PosedSpace(canon, faces, posed, fwd, 0.05, 0.02), 1)


def test_rays_map_back_through_inverse_skinning():
    canon, src = _ball_source()
    gen = torch.Generator().manual_seed(0)
    idx = np.concatenate([src.person_idx, src.background_idx])
    b = src.rays(idx, 32, gen)
    pts = b.points[b.valid]
    assert len(pts) and abs(float(pts[:, 0].mean())) < 0.05  # back near x = 0
    sigma = torch.where((b.points.norm(dim=-1) < 0.3) & b.valid, 200.0, 0.0)
    _, alpha = composite_rays(sigma, torch.ones(*sigma.shape, 3), b.deltas)
    assert alpha[b.label == PERSON].mean() > 0.9
    assert (b.label == BACKGROUND).any() and alpha[b.label == BACKGROUND].mean() < 0.1
    assert np.allclose(b.rgb.numpy(), 0.3, atol=1 / 255)


def test_memory_does_not_grow_with_samples_per_ray():
    _, src = _ball_source(64)
    assert src.nbytes() < 64 * 64 * 40 + 3000 * 300  # per-pixel maps and the posed body (mesh, transforms, search structures) only


def test_posed_to_canonical_round_trip_on_the_body(body):
    """Points near a posed body's surface map to canonical points that skin back to where they were."""
    pose = body.make_pose({"l_shoulder": [0, 0, -0.6], "r_elbow": [0.0, -0.9, 0.0], "l_knee": [0.5, 0, 0], "spine2": [0.2, 0, 0]})
    posed = body.pose(pose)
    cam = Camera.orbit(20, 5, 3.2, 45, 96, 128, target=(0, 0.85, 0))
    mask = rasterize(cam, posed.vertices, body.faces).mask.numpy().astype(np.float32)
    img = np.full((128, 96, 3), 0.5, np.float32)
    src = PhotoSource(img, mask, cam, PosedSpace.of(body, pose, 0.04, 0.02), 2)
    b = src.rays(src.person_idx[::7], 24, torch.Generator().manual_seed(1))
    assert b.valid.float().mean() > 0.1
    back = body.lbs(b.points[b.valid], pose)  # the body's own forward skinning (canonical nearest vertex)
    err = (back - b.posed[b.valid]).norm(dim=-1)
    assert float(err.median()) < 0.002 and float(torch.quantile(err, 0.99)) < 0.02
    assert src.mask_coverage > 0.95


def test_seams_mark_one_limb_over_another_not_the_surface_running_on_or_the_silhouette():
    """Colour is distrusted where a small fit error hands pixels to the wrong limb: an arm over the
    trunk (a depth step) and an arm pressed against it (two limbs, a small step); not where the
    surface runs on from trunk to arm at equal depth, and not along the silhouette."""
    from pfavatar.avatar.photo_rays import seams

    face = np.full((40, 60), -1)
    depth = np.zeros((40, 60), np.float32)
    face[5:35, 5:40], depth[5:35, 5:40] = 0, 3.0  # trunk (limb 0)
    face[5:35, 40:50], depth[5:35, 40:50] = 1, 3.0  # limb 1 running on at the same depth (a shoulder)
    face[10:30, 15:20], depth[10:30, 15:20] = 1, 2.85  # limb 1 in front of the trunk
    face[10:30, 50:55], depth[10:30, 50:55] = 2, 3.03  # limb 2 pressed against limb 1
    limbs = np.array([0, 1, 2])
    marked = seams(face, depth, limbs, 2)
    assert marked[20, 14] and marked[20, 21] and marked[20, 17]  # around and on the arm in front
    assert marked[20, 50] and marked[20, 49]  # two limbs meeting with a step
    assert not marked[20, 40] and not marked[20, 39]  # the surface running on
    assert not marked[20, 5] and not marked[5, 30] and not marked[34, 30]  # the silhouette
    assert not seams(face, depth, limbs, -1).any()


def test_pixels_by_a_seam_teach_the_silhouette_but_no_colour():
    """With an edge margin, the untrusted person pixels are still drawn as person rays (the
    silhouette), carry trusted=False, and give no surface-colour point."""
    from pfavatar.body.anny_model import AnnyModel
    from pfavatar.body.outfit_regions import limb_labels

    body = AnnyModel().build({})
    pose = body.make_pose({"l_shoulder": [0.0, 0.0, 1.1], "l_elbow": [0.0, -1.4, 0.0]})  # the left forearm across the chest
    cam = Camera.orbit(0, 5, 2.6, 45, 96, 128, target=(0, 0.9, 0))
    frags = rasterize(cam, torch.as_tensor(np.asarray(body.pose(pose).vertices), dtype=torch.float32), torch.as_tensor(np.asarray(body.faces)))
    mask = (frags.face.numpy() >= 0).astype(np.float32)
    img = np.full((128, 96, 3), 0.5, np.float32)
    space = PosedSpace.of(body, pose, 0.04, 0.02)
    limbs = limb_labels(body).numpy()[np.asarray(body.faces)[:, 0]]
    plain = PhotoSource(img, mask, cam, space, 1)
    careful = PhotoSource(img, mask, cam, space, 1, 0.02, limbs)
    assert plain.trusted.all()
    untrusted = (~careful.trusted) & (careful.label == PERSON)
    assert 0.02 < untrusted.sum() / (careful.label == PERSON).sum() < 0.5
    assert np.array_equal(careful.person_idx, plain.person_idx)  # every person pixel still teaches the silhouette
    assert len(careful.surface_points) == len(plain.surface_points) - int((untrusted & (frags.face.numpy().reshape(-1) >= 0)).sum())
    batch = careful.rays(careful.person_idx, 4, torch.Generator().manual_seed(0))
    assert np.array_equal(batch.trusted.numpy(), careful.trusted[careful.person_idx])


def test_kept_faces_leave_the_rest_of_a_close_up_unknown():
    """A face close-up kept to the head: the shoulders and chest at the bottom of the frame are
    neither person nor background rays and give no colour; the head's pixels still do."""
    from pfavatar.avatar.photo_rays import UNKNOWN
    from pfavatar.body.anny_model import AnnyModel

    body = AnnyModel().build({})
    pose = body.zero_pose()
    top = float(body.vertices[:, 1].max())
    cam = Camera.orbit(0, 0, 0.9, 40, 96, 128, target=(0, top - 0.2, 0))
    frags = rasterize(cam, body.pose(pose).vertices, body.faces)
    mask = (frags.face.numpy() >= 0).astype(np.float32)
    img = np.full((128, 96, 3), 0.5, np.float32)
    space = PosedSpace.of(body, pose, 0.04, 0.02)
    head = body.region_mask("head")[body.faces].all(1).numpy()
    whole = PhotoSource(img, mask, cam, space, 1)
    kept = PhotoSource(img, mask, cam, space, 1, keep_faces=head)
    face = frags.face.numpy().reshape(-1)
    on_head = (face >= 0) & head[np.maximum(face, 0)]
    low = np.zeros((128, 96), bool)
    low[-10:] = True  # the frame's bottom rows: chest and shoulders, well away from the head
    low = low.reshape(-1) & (mask.reshape(-1) > 0)
    assert low.any() and on_head.sum() > 500
    assert (kept.label[low] == UNKNOWN).all() and (whole.label[low] == PERSON).all()
    assert (kept.label[on_head] == PERSON).all()
    assert set(kept.person_idx) <= set(whole.person_idx) and len(kept.person_idx) < len(whole.person_idx)
    assert head[kept.surface_face].mean() > 0.9  # its colours land on the head (the rest: within KEEP_MARGIN of it, the neck)


def test_blur_averages_the_person_without_the_background():
    from pfavatar.avatar.photo_rays import blur_in_mask

    img = np.zeros((64, 64, 3), np.float32)
    img[:] = (1.0, 0.0, 0.0)  # a red wall
    person = np.zeros((64, 64), bool)
    person[8:56, 16:48] = True
    stripes = np.where((np.arange(64) // 2) % 2 == 0, 0.0, 1.0)[:, None, None]  # 2 px black and white stripes
    img[person] = np.broadcast_to(stripes, (64, 64, 3))[person]
    out = blur_in_mask(img, person, 3.0)
    assert np.array_equal(out[~person], img[~person])  # the wall is left as it was
    inner = out[12:52, 20:44]
    assert np.abs(inner - 0.5).max() < 0.05  # the stripes average to grey
    assert np.abs(out[person][:, 0] - out[person][:, 1]).max() < 1e-5  # and no red bleeds in at the border


def test_blur_radius_is_metres_at_the_body():
    """The same ball seen from twice as far gets half the blur in pixels: its stripes keep the
    same contrast per metre of surface."""
    canon, faces = _sphere()
    space = PosedSpace(canon, faces, canon, np.broadcast_to(np.eye(4), (len(canon), 4, 4)).copy(), 0.05, 0.02)
    size = 192
    spread = []
    for dist in (2.0, 4.0):
        cam = Camera.orbit(0, 0, dist, 40, size, size)
        pix, _ = cam.project(canon)
        c, rad = pix.mean(0), np.abs(pix - pix.mean(0)).max()
        xx, yy = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5)
        mask = ((xx - c[0]) ** 2 + (yy - c[1]) ** 2 < rad**2).astype(np.float32)
        metres = (yy - size / 2) * dist / float(cam.K[1, 1])  # height on the ball's plane
        img = np.repeat((np.floor(metres / 0.04) % 2)[..., None], 3, 2).astype(np.float32)  # 4 cm black and white stripes
        sharp = PhotoSource(img, mask, cam, space, 1).image.float()[torch.as_tensor(mask.reshape(-1) > 0)]
        soft = PhotoSource(img, mask, cam, space, 1, blur=0.02).image.float()[torch.as_tensor(mask.reshape(-1) > 0)]
        spread.append(float(soft.std() / sharp.std()))
    assert spread[0] < 0.6 and abs(spread[0] - spread[1]) < 0.1
