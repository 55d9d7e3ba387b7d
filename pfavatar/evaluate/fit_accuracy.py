"""How close an album body fit (bodyfit/<subject>/fit.json) is to a synthetic album's ground truth.

The avatar's quality hinges on the per-photo body pose and camera the album term is fitted
with, and image metrics on the finished avatar cannot tell a bad fit from a bad field; on a
synthetic album the true body, poses and cameras are known, so the fit is scored directly:

- `pa_mpjpe_mm`: OpenPose-18 error after a similarity (Procrustes) alignment: the articulation
  alone, blind to the global placement and to the depth/scale ambiguity of one photo;
- `pa_mpjpe_seen_mm`: the same over the keypoints the photo shows (the synthetic album's true
  2D keypoints): a face close-up says nothing of the legs, and where no photo looks the avatar
  takes no colour from the fit;
- `mpjpe_mm`: hip-centred error in each one's camera frame: articulation plus orientation;
- `rotation_error_deg`: the body's global orientation seen from the camera, fitted vs true;
- `obliquity_error_deg`: how far the fitted body is turned from square-on to its camera (facing
  it or facing away, 0-90 degrees) minus how far the true body is: negative when the fit sees the
  body squarer to the camera than it stands (a turned torso's keypoints look less foreshortened
  to the detector than the joints are);
- `silhouette_iou`: the fitted body through the fitted camera against the true full silhouette
  (what the album term's rays see);
- `registration_cm`: the median distance, on the true canonical body, between the surface point
  each pixel shows under the fit and the one it truly shows (pixels both bodies cover): how far
  from where it belongs the album term puts a photo's colour, the error a texture pays for (the
  two bodies share the model's topology, so the fit's triangle and barycentrics are read on the
  true body: distances in the truth's own centimetres, whatever size the fit gave the body);
- `shape_vertex_error_mm`: canonical (A-pose) vertex distance, fitted vs true shape.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import torch

from pfavatar.body.anny_model import AnnyModel
from pfavatar.body.camera import Camera
from pfavatar.body.model import Body, CanonicalPose, Pose
from pfavatar.body.raster import interpolate, rasterize, render_mesh
from pfavatar.body.world import FRONT
from pfavatar.pose.openpose import HIPS  # their midpoint is the root of MPJPE
from pfavatar.synth.generator import photo_pose

PHOTO_METRICS = ("pa_mpjpe_mm", "pa_mpjpe_seen_mm", "mpjpe_mm", "rotation_error_deg", "obliquity_error_deg", "silhouette_iou",
                 "registration_cm")


def procrustes_align(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """`src` (N, 3) moved by the similarity (scale, rotation, translation) that best fits it to
    `dst` in least squares (Umeyama 1991; reflections excluded)."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    U, S, Vt = np.linalg.svd(b.T @ a)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    scale = float(np.trace(np.diag(S) @ D) / max((a**2).sum(), 1e-12))
    return scale * a @ R.T + mu_d


def rotation_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle of the rotation taking 3x3 rotation `a` to `b`."""
    cos = (np.trace(a.T @ b) - 1.0) / 2.0
    return math.degrees(math.acos(float(np.clip(cos, -1.0, 1.0))))


def obliquity_deg(orient: np.ndarray) -> float:
    """How far a body with camera-frame orientation `orient` (3, 3) is turned from square-on to
    the camera, about the vertical: 0 facing it or facing away, 90 in profile."""
    f = orient @ FRONT
    turn = abs(math.degrees(math.atan2(f[0], -f[2])))  # 0: facing the camera, 180: facing away
    return min(turn, 180.0 - turn)


def silhouette_iou(body: Body, pose: Pose, camera: Camera, silhouette: np.ndarray) -> float:
    """IoU of the posed body's coverage through `camera` (resized to the silhouette) against a
    (H, W) bool silhouette; both thresholded at half coverage."""
    cam = camera.resized(silhouette.shape[1], silhouette.shape[0])
    alpha = render_mesh(cam, body.pose(pose).vertices, body.faces, light=None, supersample=2).alpha > 0.5
    union = np.logical_or(alpha, silhouette).sum()
    return float(np.logical_and(alpha, silhouette).sum() / union) if union else 1.0


def _require_shared_topology(fitted: Body, true: Body) -> None:
    if fitted.vertices.shape != true.vertices.shape or not torch.equal(fitted.faces, true.faces):
        raise ValueError(f"fitted body ({fitted.name}, {len(fitted.vertices)} vertices) and true body "
                         f"({true.name}, {len(true.vertices)} vertices) do not share a topology")


def registration_cm(fit_body: Body, fit_pose: Pose, fit_cam: Camera, true_body: Body, true_pose: Pose,
                    true_cam: Camera, size: tuple[int, int]) -> float | None:
    """`registration_cm` of one photo at `size` (H, W); None where the two bodies share no pixel."""
    _require_shared_topology(fit_body, true_body)
    H, W = size
    fitted = rasterize(fit_cam.resized(W, H), fit_body.pose(fit_pose).vertices, fit_body.faces)
    true = rasterize(true_cam.resized(W, H), true_body.pose(true_pose).vertices, true_body.faces)
    both = fitted.mask & true.mask
    if not bool(both.any()):
        return None
    canonical = true_body.vertices.float()
    d = (interpolate(fitted, true_body.faces, canonical) - interpolate(true, true_body.faces, canonical)).norm(dim=-1)
    return 100.0 * float(d[both].median())


def _placed(body: Body, pose: Pose, camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World keypoints (18, 3), hip-centred camera-frame keypoints (18, 3) and the body's global
    orientation in the camera frame (3, 3)."""
    posed = body.pose(pose)
    kp = body.keypoints(posed)[0]
    cam_kp = camera.to_camera(kp).numpy().astype(np.float64)
    root = cam_kp[list(HIPS)].mean(0)
    orient = camera.w2c[:3, :3] @ posed.transforms[body.joint_index("pelvis")][:3, :3]
    return kp.numpy().astype(np.float64), cam_kp - root, orient.numpy().astype(np.float64)


def _pa_mpjpe_mm(fit_kp: np.ndarray, true_kp: np.ndarray) -> float:
    return 1000.0 * float(np.linalg.norm(procrustes_align(fit_kp, true_kp) - true_kp, axis=1).mean())


def photo_errors(fit_body: Body, fit_pose: Pose, fit_cam: Camera, true_body: Body, true_pose: Pose,
                 true_cam: Camera, silhouette: np.ndarray, seen: np.ndarray | None = None) -> dict[str, float]:
    """The per-photo figures of one fitted photo (see the module docstring); `seen` (18,) bool
    marks the keypoints the photo shows (None: all)."""
    fit_kp, fit_rel, fit_rot = _placed(fit_body, fit_pose, fit_cam)
    true_kp, true_rel, true_rot = _placed(true_body, true_pose, true_cam)
    seen = np.ones(len(true_kp), bool) if seen is None or seen.sum() < 4 else seen
    return {
        "pa_mpjpe_mm": _pa_mpjpe_mm(fit_kp, true_kp),
        "pa_mpjpe_seen_mm": _pa_mpjpe_mm(fit_kp[seen], true_kp[seen]),
        "mpjpe_mm": 1000.0 * float(np.linalg.norm(fit_rel - true_rel, axis=1).mean()),
        "rotation_error_deg": rotation_angle_deg(fit_rot, true_rot),
        "obliquity_error_deg": obliquity_deg(fit_rot) - obliquity_deg(true_rot),
        "silhouette_iou": silhouette_iou(fit_body, fit_pose, fit_cam, silhouette),
        "registration_cm": registration_cm(fit_body, fit_pose, fit_cam, true_body, true_pose, true_cam, silhouette.shape),
    }


def shape_vertex_error_mm(fitted: Body, true: Body, scale_aligned: bool = False) -> float:
    """Mean canonical vertex distance; the two bodies must share a topology. `scale_aligned`
    first scales the fitted body about its feet (the canonical origin) by the least-squares
    factor: what is left is the error of the proportions, which photos can show (absolute size
    they cannot)."""
    _require_shared_topology(fitted, true)
    v = fitted.vertices
    if scale_aligned:
        v = v * float((v * true.vertices).sum() / (v * v).sum())
    return 1000.0 * float((v - true.vertices).norm(dim=-1).mean())


def fit_accuracy(fit: dict, album_dir: Path) -> dict:
    """Score a fit dict (bodyfit's fit.json) against the synthetic album `album_dir`.

    Returns {"photos": [{"id", *PHOTO_METRICS, "used"}], "mean": {*PHOTO_METRICS (None without a fitted
    photo), "shape_vertex_error_mm", "shape_vertex_error_scaled_mm", "height_ratio" (fitted / true standing height),
    "max_used_rotation_error_deg" (the worst photo the avatar is built from),
    "photos_fitted", "photos_used", "photos_unfitted"}}."""
    album_dir = Path(album_dir)
    if fit["body"].get("model", "anny") != "anny":
        raise ValueError(f"only Anny fits can be scored against a synthetic album, got {fit['body']['model']!r}")
    bodies: dict[str, Body] = {}

    def body_of(spec: dict) -> Body:
        """Built once per shape and canonical pose (a ground-truth fit shares the true body)."""
        key = json.dumps({"shape": spec["shape"], "canonical": spec["canonical"]}, sort_keys=True)
        if key not in bodies:
            bodies[key] = AnnyModel().build(spec["shape"], CanonicalPose(**spec["canonical"]))
        return bodies[key]

    true_body = body_of(json.loads((album_dir / "gt" / "subject.json").read_text())["body"])
    truth = photo_pose(album_dir, true_body)
    fit_body = body_of(fit["body"])
    rows = []
    unfitted = 0
    for photo in fit["photos"]:
        if not photo.get("fitted"):
            unfitted += 1
            continue
        if photo["id"] not in truth:
            raise ValueError(f"photo {photo['id']!r} is not in the synthetic album {album_dir}")
        true_pose, true_cam = truth[photo["id"]]
        sil = cv2.imread(str(album_dir / "gt" / "silhouettes" / f"{photo['id']}.png"), cv2.IMREAD_GRAYSCALE) > 127
        pose = Pose.from_json(photo["pose"], fit_body.joint_names)
        kp_file = album_dir / "gt" / "keypoints" / f"{photo['id']}.json"
        seen = np.asarray(json.loads(kp_file.read_text())["body"])[:, 2] > 0 if kp_file.is_file() else None
        row = photo_errors(fit_body, pose, Camera.from_json(photo["camera"]), true_body, true_pose, true_cam, sil, seen)
        rows.append({"id": photo["id"], **row, "used": bool(photo.get("used"))})
    mean: dict[str, float | int | None] = {}
    for k in PHOTO_METRICS:
        values = [r[k] for r in rows if r[k] is not None]
        mean[k] = float(np.mean(values)) if values else None
    used = [r["rotation_error_deg"] for r in rows if r["used"]]
    mean["max_used_rotation_error_deg"] = max(used) if used else None
    mean["shape_vertex_error_mm"] = shape_vertex_error_mm(fit_body, true_body)
    mean["shape_vertex_error_scaled_mm"] = shape_vertex_error_mm(fit_body, true_body, scale_aligned=True)
    mean["height_ratio"] = float(fit_body.vertices[:, 1].max() / true_body.vertices[:, 1].max())
    mean.update(photos_fitted=len(rows), photos_used=sum(r["used"] for r in rows), photos_unfitted=unfitted)
    return {"photos": rows, "mean": mean}


def refined_fit(fit: dict, photo_params: list[dict]) -> dict:
    """`fit` (fit.json) with the cameras and poses BoothAvatar refined (boothavatar's
    photo_params.json rows with a `w2c`, a `pose`) in place of the fitted ones: to score the fit
    after refinement."""
    rows = {r["id"]: r for r in photo_params}
    photos = []
    for p in fit["photos"]:
        r = rows.get(p["id"], {})
        if "w2c" in r:
            p = {**p, "camera": {**p["camera"], "w2c": r["w2c"]}}
        if "pose" in r:
            p = {**p, "pose": r["pose"]}
        photos.append(p)
    return {**fit, "photos": photos}
