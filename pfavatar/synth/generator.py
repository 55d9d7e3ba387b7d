"""Synthetic OOTD albums with 3D ground truth, deterministic by seed.

Layout of `data/synth/<name>/` (all PNG 8-bit; masks 255 = person):

    images/img_0001.png ...        the album: what the preprocessing stage reads like any album
    gt/subject.json                body model + phenotype + canonical pose, stature_m, look (outfit), class word, seed
    gt/texture.png                 the baked UV texture (Anny UV layout, row 0 = v 1)
    gt/views/rgb_000.png ... 270   canonical A-pose at yaw 0/90/180/270, gt_size px (PuzzleIOI protocol)
    gt/views/mask_000.png ...      their masks
    gt/views/cameras.json          {"000": Camera.to_json(), ...} and the light used
    gt/photos.json                 per photo: camera, body pose (Pose.to_json), framing, view, light, occluded
    gt/masks/img_0001.png          visible person mask of each photo (occluders removed)
    gt/silhouettes/img_0001.png    full body silhouette of each photo (occluders ignored)
    gt/keypoints/img_0001.json     true OpenPose keypoints (culled), same format as the pose stage's
    manifest.json                  written by the entry point

`load_body(album_dir)` rebuilds the subject's canonical `Body`; `photo_pose(...)` its poses;
`ground_truth_fit(...)` puts them in the body-fit record format.
"""

from __future__ import annotations

import json
import logging
import zlib
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from pfavatar.body.anny_model import AnnyModel
from pfavatar.body.camera import Camera
from pfavatar.body.model import Body, CanonicalPose, Pose
from pfavatar.body.poses import PoseSampling, random_pose, walk_pose
from pfavatar.body.raster import Light, render_mesh
from pfavatar.body.sampler import view_label
from pfavatar.body.skeleton import project_keypoints
from pfavatar.io.atomic import write_json
from pfavatar.io.images import write_png
from pfavatar.synth.appearance import Look, bake_texture, sample_look
from pfavatar.synth.config import SynthConfig
from pfavatar.synth.scene import FRAMINGS, background, light, occluder, place_camera

log = logging.getLogger(__name__)
GT_YAWS = (0, 90, 180, 270)
GT_FOV = 40.0


def album_seed(cfg: SynthConfig, name: str) -> int:
    return (cfg.seed * 1_000_003 + zlib.crc32(name.encode())) % (2**32)


def sample_subject(rng: np.random.Generator, cfg: SynthConfig) -> tuple[dict, Look, str]:
    jitter = float(rng.uniform(0.0, 0.15))
    gender = cfg.gender if cfg.gender >= 0 else (1.0 - jitter if rng.random() < 0.5 else jitter)
    shape = {"gender": gender, "age": float(rng.uniform(0.62, 0.85)), "muscle": float(rng.uniform(0.3, 0.7)),
             "weight": float(rng.uniform(0.3, 0.7)), "height": float(rng.uniform(0.3, 0.8)),
             "proportions": float(rng.uniform(0.3, 0.7)), **cfg.shape}  # drawn first: the rest of the album stays put
    look = sample_look(rng, cfg.pattern)
    word = cfg.class_word or ("woman" if gender >= 0.5 else "man")
    return shape, look, word


def gt_camera(body: Body, yaw: int, size: int) -> Camera:
    """The fixed ground-truth camera: yaw `yaw` around the standing body, whole body in frame."""
    top = float(body.vertices[:, 1].max())
    radius = 1.15 * top / (2 * np.tan(np.radians(GT_FOV) / 2))
    return Camera.orbit(yaw, 0.0, radius, GT_FOV, size, size, target=(0.0, 0.5 * top, 0.0))


def gt_light(camera: Camera) -> Light:
    """Soft light from the viewer and above, the same for every GT view."""
    d = -camera.c2w[:3, 2].numpy() + np.array([0.0, 0.6, 0.0])
    return Light(tuple(float(v) for v in d), ambient=0.6, diffuse=0.45)






def load_body(album: str | Path) -> Body:
    """The canonical body of a synthetic album's subject."""
    subj = json.loads((Path(album) / "gt" / "subject.json").read_text())
    canon = CanonicalPose(**subj["body"]["canonical"])
    return AnnyModel().build(subj["body"]["shape"], canon)


def photo_pose(album: str | Path, body: Body) -> dict[str, tuple[Pose, Camera]]:
    """{photo id: (true body pose, camera)} of a synthetic album."""
    photos = json.loads((Path(album) / "gt" / "photos.json").read_text())["photos"]
    return {p["id"]: (Pose.from_json(p["pose"], body.joint_names), Camera.from_json(p["camera"])) for p in photos}


def album_samples(album: str | Path, root: str | Path, class_word: str = "person") -> dict:
    """A prep-style samples record (samples.json) of a synthetic album's photos with their true
    masks, paths relative to `root`: lets the album term run on ground truth without the prep stage."""
    album, root = Path(album), Path(root)
    gt = json.loads((album / "gt" / "photos.json").read_text())
    rel = album.relative_to(root)
    return {"subject": album.name, "token": "sks", "class_word": class_word, "samples": [
        {"id": p["id"], "kind": "photo", "image": str(rel / "images" / f"{p['id']}.png"),
         "mask": str(rel / "gt" / "masks" / f"{p['id']}.png"), "width": gt["width"], "height": gt["height"]}
        for p in gt["photos"]]}


def true_stature(subject: dict) -> float:
    """A synthetic subject's stature (m) from its gt/subject.json (albums from before the record
    held `stature_m` get it from their body)."""
    if "stature_m" in subject:
        return float(subject["stature_m"])
    body = subject["body"]
    return AnnyModel().build(body["shape"], CanonicalPose(**body["canonical"])).stature


def ground_truth_fit(album: str | Path, ids: list[str]) -> dict:
    """A body-fit record (bodyfit's fit.json format) of photos `ids` holding the true body, poses
    and cameras: the oracle the album term can be run with, and the zero of `fit_accuracy`."""
    album = Path(album)
    subject = json.loads((album / "gt" / "subject.json").read_text())
    gt = json.loads((album / "gt" / "photos.json").read_text())
    photos = {p["id"]: p for p in gt["photos"]}
    missing = sorted(set(ids) - set(photos))
    if missing:
        raise ValueError(f"photos {missing} are not in the synthetic album {album}")
    stature = round(true_stature(subject), 4)
    return {"source": "ground_truth", "body": subject["body"],
            "stature": {"value_m": stature, "given_m": stature, "source": "ground_truth"}, "photos": [
        {"id": i, "width": gt["width"], "height": gt["height"], "fitted": True, "used": True,
         "camera": photos[i]["camera"], "pose": photos[i]["pose"], "keypoint_error": None, "silhouette_iou": None}
        for i in ids]}


def write_gt_views(folder: Path, body, draw, size: int) -> None:
    """The canonical body's ground-truth views (yaw 0/90/180/270 over white) and their cameras.json."""
    cams = {}
    for yaw in GT_YAWS:
        cam = gt_camera(body, yaw, size)
        r = draw(cam, body.vertices, gt_light(cam), (1.0, 1.0, 1.0))
        write_png(folder / f"rgb_{yaw:03d}.png", r.rgb)
        write_png(folder / f"mask_{yaw:03d}.png", r.alpha)
        cams[f"{yaw:03d}"] = cam.to_json()
    write_json(folder / "cameras.json", {"cameras": cams, "background": [1.0, 1.0, 1.0],
                                         "light": "gt_light: from the viewer and 0.6 above; ambient 0.6, diffuse 0.45"})


def generate(cfg: SynthConfig, name: str, out: Path) -> dict:
    """Write a whole album into the (empty) folder `out`; returns a summary."""
    rng = np.random.default_rng(album_seed(cfg, name))
    shape, look, word = sample_subject(rng, cfg)
    body = AnnyModel().build(shape)
    texture = bake_texture(body, look, cfg.texture_size, rng)
    gt = out / "gt"
    write_png(gt / "texture.png", texture)
    write_json(gt / "subject.json", {"name": name, "seed": album_seed(cfg, name), "class_word": word,
                                     "body": body.to_json(), "stature_m": round(body.stature, 4),
                                     "look": look.to_json(), "description": look.describe()})
    tex = torch.from_numpy(texture)

    def draw(camera, verts, lt, bg):
        return render_mesh(camera, verts, body.faces, uv=body.uv, uv_faces=body.uv_faces, texture=tex,
                           light=lt, background=bg, supersample=cfg.supersample)

    write_gt_views(gt / "views", body, draw, cfg.gt_size)
    records = []
    for i in tqdm(range(cfg.n_photos), desc=f"synth {name}", leave=False):
        pid = f"img_{i + 1:04d}"
        if rng.random() < cfg.walk_probability:
            phase = float(rng.random())
            pose, pose_kind = walk_pose(body, phase), f"walk {phase:.2f}"
        else:
            pose = random_pose(body, rng, PoseSampling(scale=cfg.pose_scale, arms_down=0.7, keep_probability=0.3))
            pose_kind = "random"
        posed = body.pose(pose)
        kp, _ = body.keypoints(posed)
        framing = FRAMINGS[int(rng.choice(len(FRAMINGS), p=cfg.framing))]
        v = int(rng.choice(3, p=cfg.views))
        sign = 1 if rng.random() < 0.5 else -1
        azimuth = float([rng.uniform(-50, 50), sign * rng.uniform(60, 120), rng.uniform(140, 220)][v])
        cam, cam_info = place_camera(rng, kp.numpy(), float(posed.vertices[:, 1].max()), framing, azimuth, cfg.width, cfg.height)
        lt, light_info = light(rng, cam)
        bg = background(rng, cfg.width, cfg.height)
        r = draw(cam, posed.vertices, lt, bg)
        rgb, person = r.rgb.copy(), r.alpha.copy()
        occ = occluder(rng, r.alpha) if rng.random() < cfg.occluder_probability else None
        if occ is not None:
            m, colour = occ
            rgb[m] = colour[m]
            person[m] = 0.0
        exposure = float(rng.uniform(0.85, 1.15))
        rgb = np.clip(rgb * exposure + rng.normal(0, 0.012, rgb.shape), 0, 1)
        write_png(out / "images" / f"{pid}.png", rgb)
        write_png(gt / "masks" / f"{pid}.png", person)
        write_png(gt / "silhouettes" / f"{pid}.png", r.alpha)
        sk = project_keypoints(body, cam, posed)
        write_json(gt / "keypoints" / f"{pid}.json", sk.to_json(cfg.width, cfg.height))
        records.append({"id": pid, "image": f"images/{pid}.png", "camera": cam.to_json(), "pose": pose.to_json(body.joint_names),
                        "pose_kind": pose_kind, "view": view_label(azimuth), **cam_info, "light": light_info,
                        "exposure": exposure, "occluded": occ is not None})
    write_json(gt / "photos.json", {"width": cfg.width, "height": cfg.height, "photos": records})
    return {"name": name, "photos": cfg.n_photos, "class_word": word, "description": look.describe(), "shape": shape}
