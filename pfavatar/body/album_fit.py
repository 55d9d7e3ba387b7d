"""The album body fit's inputs and record: what the fit sees of each photo, and fit.json (the
shared body and, per photo, its pose, camera, errors and whether it is used, or why not)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pfavatar.body.camera import Camera
from pfavatar.body.model import Body, BodyModel, CanonicalPose, Pose


@dataclass
class PhotoInput:
    """What the fit sees of one photo: keypoints (18, 3) x, y, confidence in pixels of (width, height)."""

    id: str
    keypoints: np.ndarray
    width: int
    height: int
    mask: np.ndarray | None = None  # person mask (any size, same aspect), > 0.5 = person
    image: np.ndarray | None = None  # the photo, RGB in [0, 1] (any size, same aspect): decides the facing by colour
    focal_px: float | None = None  # focal length in pixels at (width, height), e.g. from EXIF
    face_seen: bool = False  # a face detector found the person's face and Face Mesh, where it ran, found it too (pose stage): the body does not face away
    face_box: tuple[float, float, float, float] | None = None  # that face's box (x0, y0, x1, y1 px)
    face_direction: np.ndarray | None = None  # (3,) which way that face points, in the frame of the ray through the box's centre (pose stage's face.direction)
    world: np.ndarray | None = None  # (18, 3) the detector's 3D keypoints in the camera's axes (x right, y down, z away), any scale


@dataclass
class PhotoFit:
    id: str
    pose: Pose | None  # body pose (rotations relative to the canonical pose); None when not fitted
    camera: Camera | None  # at the photo's (width, height)
    keypoint_error: float = float("nan")  # mean keypoint error / person height in the image
    keypoint_error_px: float = float("nan")
    keypoints_used: int = 0
    silhouette_iou: float = float("nan")  # fitted body vs person mask
    facing: dict = field(default_factory=dict)  # the chosen facing hypothesis, and how far its colours are from the other photos'
    used: bool = False
    reason: str = ""

    def to_json(self, body: Body) -> dict:
        row = {"id": self.id, "fitted": self.pose is not None, "used": self.used, "keypoints": self.keypoints_used}
        if self.pose is not None:
            row.update(camera=self.camera.to_json(), width=self.camera.width, height=self.camera.height,
                       pose=self.pose.to_json(body.joint_names), keypoint_error=round(self.keypoint_error, 5),
                       keypoint_error_px=round(self.keypoint_error_px, 3), silhouette_iou=round(self.silhouette_iou, 4),
                       facing=self.facing)
        if self.reason:
            row["reason"] = self.reason
        return row


@dataclass
class AlbumFit:
    body: Body  # the fitted canonical body (shared shape)
    photos: list[PhotoFit]
    source: str = "fitted"
    stature: dict = field(default_factory=dict)  # {"value_m", "given_m", "source": given | fitted | ground_truth}
    girth: dict = field(default_factory=dict)  # {"parameter", "start", "value", "area_ratio_start", "area_ratio", "photos"}: the masks' girth step, when it ran

    def to_json(self) -> dict:
        return {"source": self.source, "body": self.body.to_json(), "stature": self.stature,
                **({"girth": self.girth} if self.girth else {}), "photos": [p.to_json(self.body) for p in self.photos]}

    def by_id(self) -> dict[str, PhotoFit]:
        return {p.id: p for p in self.photos}

    @classmethod
    def from_json(cls, d: dict, model: BodyModel) -> "AlbumFit":
        """Read back `to_json` (or a synthetic album's ground-truth record) with the body model it names."""
        b = d["body"]
        if b["model"] != model.name:
            raise ValueError(f"the fit is of body model {b['model']!r}, the config asks for {model.name!r}")
        body = model.build(b["shape"], CanonicalPose(**b["canonical"]))
        photos = []
        for r in d["photos"]:
            fitted = r.get("fitted", True)
            photos.append(PhotoFit(
                r["id"], Pose.from_json(r["pose"], body.joint_names) if fitted else None,
                Camera.from_json(r["camera"]) if fitted else None,
                keypoint_error=_num(r.get("keypoint_error")), keypoint_error_px=_num(r.get("keypoint_error_px")),
                keypoints_used=int(r.get("keypoints", 0)), silhouette_iou=_num(r.get("silhouette_iou")),
                used=bool(r.get("used", fitted)), reason=r.get("reason", ""), facing=r.get("facing") or {}))
        return cls(body, photos, d.get("source", "fitted"), d.get("stature") or {}, d.get("girth") or {})


def _num(v) -> float:
    return float("nan") if v is None else float(v)
