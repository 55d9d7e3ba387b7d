"""Anny (NAVER, Apache-2.0; MakeHuman-derived data shipped in its wheel) as a `BodyModel`.

Anny is Z-up, faces -Y, its left is +X; `ANNY_TO_WORLD` turns that into the world convention
(+Y up, facing +Z) at this boundary and nowhere else. Shape parameters are Anny's phenotypes
(gender 0 male .. 1 female, age 0.67 young adult .. 1 old, muscle, weight, height,
proportions; each in [0, 1], default 0.5). The body keypoints come from Anny's COCO
regressor (neck = mid-shoulders), the hands from its finger joints plus fingertip vertices,
the part labels from its body-part segmentation (head incl. eyes and mouth, hands, feet).
Anny's own walk cycle (MPFB "crappy_experimental_female") drives IK controllers of an MPFB rig;
`pfavatar.body.motion.anny_walk` retargets it (two-bone IK). `pfavatar.body.poses.walk_pose` is a
simpler forward-kinematic one (synthetic album photos).
"""

from __future__ import annotations

import functools
import logging
import time

import numpy as np
import torch
import yaml

from pfavatar.body.cache import build_lock, cache_dir
from pfavatar.body.model import NUM_BODY_KP, NUM_HAND_KP, PARTS, BodyModel, RestBody

log = logging.getLogger(__name__)

# world = ANNY_TO_WORLD @ anny: x -> x, z (up) -> y, -y (front) -> z.
ANNY_TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

SEMANTIC = {
    "pelvis": "root", "spine1": "spine04", "spine2": "spine03", "spine3": "spine01",
    "neck": "neck01", "head": "head",
    "l_collar": "clavicle.L", "l_shoulder": "upperarm01.L", "l_elbow": "lowerarm01.L", "l_wrist": "wrist.L",
    "r_collar": "clavicle.R", "r_shoulder": "upperarm01.R", "r_elbow": "lowerarm01.R", "r_wrist": "wrist.R",
    "l_hip": "upperleg01.L", "l_knee": "lowerleg01.L", "l_ankle": "foot.L",
    "r_hip": "upperleg01.R", "r_knee": "lowerleg01.R", "r_ankle": "foot.R",
    "l_hand_tip": "finger3-1.L", "r_hand_tip": "finger3-1.R",
}
# OpenPose-18 from COCO labels (None: the neck, the mean of the shoulders).
OPENPOSE_FROM_COCO = (
    "nose", None, "right_shoulder", "right_elbow", "right_wrist", "left_shoulder", "left_elbow", "left_wrist",
    "right_hip", "right_knee", "right_ankle", "left_hip", "left_knee", "left_ankle",
    "right_eye", "left_eye", "right_ear", "left_ear",
)
SEGMENT_TO_PART = {
    "head": "head", "eye_back.L": "head", "eye_front.L": "head", "eye_back.R": "head", "eye_front.R": "head",
    "eye_cavity.L": "head", "eye_cavity.R": "head", "mouth_cavity": "head", "tongue": "head",
    "hand.L": "left_hand", "hand.R": "right_hand", "foot.L": "left_foot", "foot.R": "right_foot",
}
FEMALE_WORDS = {"woman", "girl", "lady", "female"}
MALE_WORDS = {"man", "boy", "gentleman", "male"}
EXTRA_SEGMENTS = ("eye_front.L", "eye_front.R", "eye_back.L", "eye_back.R", "mouth_cavity")


@functools.lru_cache(maxsize=2)
def load_anny(topology: str = "anny"):
    """The Anny model (built once per process; its data cached under `cache_dir('anny')`)."""
    import anny
    from anny.paths import set_anny_cache_path

    set_anny_cache_path(cache_dir("anny"))
    t0 = time.time()
    with build_lock("anny"):
        model = anny.Anny(topology=topology, skinning_method="lbs")
    log.info("Anny model ready in %.1f s (cache %s)", time.time() - t0, cache_dir("anny"))
    return model


class AnnyModel(BodyModel):
    name = "anny"

    def __init__(self, topology: str = "anny"):
        self.topology = topology

    @property
    def model(self):
        return load_anny(self.topology)

    def shape_names(self) -> list[str]:
        return list(self.model.phenotype_labels)

    def stature_parameter(self) -> str:
        return "height"

    def girth_parameter(self) -> str:
        return "weight"

    def typical_shape(self, class_word: str = "") -> dict[str, float]:
        # Anny's age 0.5 is a teenager (0.67: young adult); at age 0.7, height 0.36 is about
        # 1.70 m at gender 0.5, the adult mean (1.64 m female, 1.78 m male).
        shape = {"age": 0.7, "height": 0.36}
        word = class_word.strip().lower()
        if word in FEMALE_WORDS:
            shape["gender"] = 1.0
        elif word in MALE_WORDS:
            shape["gender"] = 0.0
        return shape

    def rest(self, shape: dict[str, float] | None = None) -> RestBody:
        import anny

        m = self.model
        shape = {k: float(v) for k, v in (shape or {}).items()}
        unknown = sorted(set(shape) - set(m.phenotype_labels))
        if unknown:
            raise ValueError(f"unknown Anny phenotype {unknown[0]!r}; known: {', '.join(m.phenotype_labels)}")
        with torch.no_grad():
            out = m(phenotype_kwargs=shape or None)
            coco = anny.KeypointsRegressor.coco(m)
        C = ANNY_TO_WORLD
        verts = out["rest_vertices"][0].double().numpy() @ C.T
        heads = out["rest_bone_heads"][0].double().numpy() @ C.T
        faces = m.faces.numpy().astype(np.int64)
        names = list(m.bone_labels)
        V, J = len(verts), len(names)

        kp_v = np.zeros((NUM_BODY_KP + 2 * NUM_HAND_KP, V))
        kp_j = np.zeros((NUM_BODY_KP + 2 * NUM_HAND_KP, J))
        W = coco.regression_weights.double().numpy()
        row = {label: W[i] for i, label in enumerate(coco.labels)}
        for k, label in enumerate(OPENPOSE_FROM_COCO):
            kp_v[k] = row[label] if label else 0.5 * (row["left_shoulder"] + row["right_shoulder"])
        dominant = m.vertex_bone_indices[:, 0].numpy()
        for h, side in enumerate(("L", "R")):
            base = NUM_BODY_KP + h * NUM_HAND_KP
            kp_v[base] = row["left_wrist" if side == "L" else "right_wrist"]
            for f in range(5):  # thumb, index, middle, ring, pinky
                chain = [f"finger{f + 1}-{i}.{side}" for i in (1, 2, 3)]
                for i, bone in enumerate(chain):
                    kp_j[base + 1 + 4 * f + i, names.index(bone)] = 1.0
                last, prev = names.index(chain[2]), names.index(chain[1])
                cand = np.flatnonzero(dominant == last)
                direction = heads[last] - heads[prev]
                tip = cand[np.argmax((verts[cand] - heads[last]) @ direction)]
                kp_v[base + 4 + 4 * f, tip] = 1.0

        idx = m.vertex_bone_indices.numpy().astype(np.int64)
        w = m.vertex_bone_weights.double().numpy()
        labels, extras = _part_labels(self.topology, faces, V)
        uv = m.texture_coordinates.double().numpy() if m.texture_coordinates is not None else None
        uv_faces = m.face_texture_coordinate_indices.numpy().astype(np.int64) if uv is not None else None
        full_shape = {k: float(shape.get(k, 0.5)) for k in m.phenotype_labels}
        return RestBody(
            name="anny", vertices=verts, faces=faces, joint_names=names, parents=[int(p) for p in m.bone_parents],
            heads=heads, skin_indices=idx, skin_weights=w, kp_vertex=kp_v, kp_joint=kp_j,
            kp_valid=np.ones(len(kp_v), dtype=bool), part_labels=labels, semantic=dict(SEMANTIC), shape=full_shape,
            uv=uv, uv_faces=uv_faces, extra_regions=extras,
        )


@functools.lru_cache(maxsize=2)
def _face_segments(topology: str) -> dict[str, np.ndarray]:
    """Per-face bool masks of Anny's body-part segmentation labels."""
    from anny.face_segmentation import get_face_segmentation_mask
    from anny.paths import get_anny_root_dir

    m = load_anny(topology)
    meta = yaml.safe_load((get_anny_root_dir() / "data/segmentation/body_parts_segmentation.yaml").read_text())
    return {label: get_face_segmentation_mask(m, [label]).numpy() for label in meta["colors"] if label != "body"}


def _part_labels(topology: str, faces: np.ndarray, V: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    segments = _face_segments(topology)
    labels = np.zeros(V, dtype=np.int64)
    for seg, part in SEGMENT_TO_PART.items():
        labels[np.unique(faces[segments[seg]])] = PARTS.index(part)
    extras = {}
    for seg in EXTRA_SEGMENTS:
        mask = np.zeros(V, dtype=bool)
        mask[np.unique(faces[segments[seg]])] = True
        extras[seg] = mask
    return labels, extras
