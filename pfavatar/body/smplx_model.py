"""SMPL-X (MPI-IS; licensed model files the user downloads) as a `BodyModel`, via the `smplx` package.

The files are read by the real loader (`smplx.SMPLX`, .npz or .pkl); this module then takes
its buffers (template, shape directions, joint regressor, kinematic tree, skinning weights)
and evaluates the rest shape with smplx's own `blend_shapes` / `vertices2joints`. SMPL-X's
pose correctives (posedirs) and expressions are not used: posing is the shared LBS of
`pfavatar.body.model`, the same for every backend.

SMPL-X is natively in the world convention (metres, +Y up, facing +Z, its left on +X), so
`SMPLX_TO_WORLD` is the identity; `_check_native_frame` verifies that on every file loaded.
Shape parameters are the betas `beta0 .. beta{n-1}` (standard deviations, missing = 0).
Body keypoints come from the joints (neck = mid-shoulders, as for Anny) and smplx's
vertex-based face keypoints (nose, eyes, ears); hands from the wrist and finger joints plus
smplx's fingertip vertices. Part labels come from the skinning weights: a vertex belongs to a
part when that part's joints hold most of its weight. SMPL-X files have no UVs.
"""

from __future__ import annotations

import contextlib
import functools
import io
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from pfavatar.body.model import NUM_BODY_KP, NUM_HAND_KP, PARTS, BodyModel, RestBody
from pfavatar.errors import ConfigError

log = logging.getLogger(__name__)

SMPLX_TO_WORLD = np.eye(3)  # native SMPL-X: +Y up, facing +Z, left +X (checked per file)
NUM_JOINTS = 55
MAX_INFLUENCES = 8  # skinning influences kept per vertex (SMPL-X uses at most a handful)
PATH_KEY = "body.smplx_path"

SEMANTIC = {
    "pelvis": "pelvis", "spine1": "spine1", "spine2": "spine2", "spine3": "spine3",
    "neck": "neck", "head": "head",
    "l_collar": "left_collar", "l_shoulder": "left_shoulder", "l_elbow": "left_elbow", "l_wrist": "left_wrist",
    "r_collar": "right_collar", "r_shoulder": "right_shoulder", "r_elbow": "right_elbow", "r_wrist": "right_wrist",
    "l_hip": "left_hip", "l_knee": "left_knee", "l_ankle": "left_ankle",
    "r_hip": "right_hip", "r_knee": "right_knee", "r_ankle": "right_ankle",
    "l_hand_tip": "left_middle1", "r_hand_tip": "right_middle1",
}
# OpenPose-18: ("joint", name) | ("vertex", smplx vertex-id name) | ("neck", None) = mid-shoulders.
OPENPOSE = (
    ("vertex", "nose"), ("neck", None),
    ("joint", "right_shoulder"), ("joint", "right_elbow"), ("joint", "right_wrist"),
    ("joint", "left_shoulder"), ("joint", "left_elbow"), ("joint", "left_wrist"),
    ("joint", "right_hip"), ("joint", "right_knee"), ("joint", "right_ankle"),
    ("joint", "left_hip"), ("joint", "left_knee"), ("joint", "left_ankle"),
    ("vertex", "reye"), ("vertex", "leye"), ("vertex", "rear"), ("vertex", "lear"),
)
FINGERS = ("thumb", "index", "middle", "ring", "pinky")  # OpenPose hand order
PART_JOINTS = {
    "head": ("head", "jaw", "left_eye_smplhf", "right_eye_smplhf"),
    "left_hand": ("left_wrist",) + tuple(f"left_{f}{i}" for f in FINGERS for i in (1, 2, 3)),
    "right_hand": ("right_wrist",) + tuple(f"right_{f}{i}" for f in FINGERS for i in (1, 2, 3)),
    "left_foot": ("left_ankle", "left_foot"),
    "right_foot": ("right_ankle", "right_foot"),
}


def find_model_file(path: str | Path, gender: str = "neutral") -> Path:
    """The SMPL-X file for `path` (a model file, or a folder holding SMPLX_<GENDER>.npz/.pkl
    directly or in an `smplx/` subfolder). Missing -> ConfigError naming body.smplx_path."""
    hint = (f"download the licensed SMPL-X model from https://smpl-x.is.tue.mpg.de and set {PATH_KEY} "
            "to its folder or .npz/.pkl file (relative to the repository root or absolute)")
    if not str(path):
        raise ConfigError(f"{PATH_KEY} is not set but body.model is smplx: {hint}")
    path = Path(path)
    if path.is_file():
        if path.suffix not in (".npz", ".pkl"):
            raise ConfigError(f"{PATH_KEY}: {path} is not an SMPL-X model file (.npz or .pkl)")
        return path
    names = [f"SMPLX_{gender.upper()}.{ext}" for ext in ("npz", "pkl")]
    tried = [folder / n for folder in (path, path / "smplx") for n in names]
    for candidate in tried:
        if candidate.is_file():
            return candidate
    what = "no such file or folder" if not path.exists() else "no " + " or ".join(names) + " in it or in smplx/"
    raise ConfigError(f"{PATH_KEY}: {path}: {what} (gender {gender!r}); {hint}")


@dataclass(frozen=True)
class SMPLXData:
    """The arrays of one loaded SMPL-X file (float64, native frame)."""

    v_template: np.ndarray  # (V, 3)
    shapedirs: np.ndarray  # (V, 3, B)
    j_regressor: np.ndarray  # (J, V)
    parents: list[int]
    weights: np.ndarray  # (V, J) lbs_weights
    faces: np.ndarray  # (F, 3)
    vertex_ids: dict[str, int]  # smplx's named keypoint vertices (nose, eyes, ears, fingertips, ...)


def load_smplx(file: Path, gender: str = "neutral", num_betas: int = 10) -> SMPLXData:
    """Read an SMPL-X file through `smplx.SMPLX` (cached per file, its mtime, gender and beta count)."""
    file = Path(file).resolve()
    return _load_smplx(file, file.stat().st_mtime_ns, gender, num_betas)


@functools.lru_cache(maxsize=4)
def _load_smplx(file: Path, mtime_ns: int, gender: str, num_betas: int) -> SMPLXData:
    import smplx
    from smplx.vertex_ids import vertex_ids

    printed = io.StringIO()
    try:
        with contextlib.redirect_stdout(printed), torch.no_grad():
            m = smplx.SMPLX(str(file), gender=gender, ext=file.suffix[1:], num_betas=num_betas,
                            use_pca=False, flat_hand_mean=True)
    except Exception as exc:  # the loader asserts, raises KeyError on missing arrays, pickle errors...
        raise ConfigError(f"{PATH_KEY}: {file} could not be loaded as an SMPL-X model "
                          f"({type(exc).__name__}: {exc})") from None
    if printed.getvalue().strip():
        log.info("smplx: %s", printed.getvalue().strip())
    data = SMPLXData(
        v_template=m.v_template.numpy().astype(np.float64), shapedirs=m.shapedirs.numpy().astype(np.float64),
        j_regressor=m.J_regressor.numpy().astype(np.float64), parents=[int(p) for p in m.parents],
        weights=m.lbs_weights.numpy().astype(np.float64), faces=np.asarray(m.faces, dtype=np.int64),
        vertex_ids=dict(vertex_ids["smplx"]),
    )
    V, J = len(data.v_template), len(data.parents)
    if J != NUM_JOINTS or data.j_regressor.shape != (J, V) or data.weights.shape != (V, J):
        raise ConfigError(f"{PATH_KEY}: {file} is not an SMPL-X model: {J} joints (SMPL-X has {NUM_JOINTS}), "
                          f"regressor {data.j_regressor.shape}, weights {data.weights.shape}")
    if max(data.vertex_ids.values()) >= V:
        raise ConfigError(f"{PATH_KEY}: {file} has {V} vertices, too few for SMPL-X's keypoint vertices "
                          "(SMPL-X has 10475)")
    return data


class SMPLXModel(BodyModel):
    name = "smplx"

    def __init__(self, model_path: str | Path, gender: str = "neutral", num_betas: int = 10):
        if gender not in ("neutral", "male", "female"):
            raise ValueError(f"SMPL-X gender must be neutral, male or female, got {gender!r}")
        self.file = find_model_file(model_path, gender)
        self.gender = gender
        self.data = load_smplx(self.file, gender, num_betas)

    def shape_names(self) -> list[str]:
        return [f"beta{i}" for i in range(self.data.shapedirs.shape[-1])]

    def shape_range(self, name: str) -> tuple[float, float]:
        return (-5.0, 5.0)  # betas, in standard deviations

    def rest(self, shape: dict[str, float] | None = None) -> RestBody:
        from smplx.joint_names import JOINT_NAMES
        from smplx.lbs import blend_shapes, vertices2joints

        d = self.data
        known = self.shape_names()
        shape = {k: float(v) for k, v in (shape or {}).items()}
        unknown = sorted(set(shape) - set(known))
        if unknown:
            raise ValueError(f"unknown SMPL-X shape parameter {unknown[0]!r}; known: beta0 .. beta{len(known) - 1}")
        betas = torch.tensor([[shape.get(k, 0.0) for k in known]], dtype=torch.float64)
        with torch.no_grad():
            v_shaped = torch.from_numpy(d.v_template)[None] + blend_shapes(betas, torch.from_numpy(d.shapedirs))
            heads = vertices2joints(torch.from_numpy(d.j_regressor), v_shaped)[0].numpy()
        verts = v_shaped[0].numpy() @ SMPLX_TO_WORLD.T
        heads = heads @ SMPLX_TO_WORLD.T
        names = list(JOINT_NAMES[:NUM_JOINTS])
        _check_native_frame(self.file, verts, heads, names, d.vertex_ids)

        idx, w = _sparse_weights(d.weights)
        kp_v, kp_j = _keypoint_regressors(len(verts), names, d.vertex_ids)
        return RestBody(
            name="smplx", vertices=verts, faces=d.faces, joint_names=names, parents=list(d.parents),
            heads=heads, skin_indices=idx, skin_weights=w, kp_vertex=kp_v, kp_joint=kp_j,
            kp_valid=np.ones(len(kp_v), dtype=bool), part_labels=_part_labels(d.weights, names),
            semantic=dict(SEMANTIC), shape={k: shape.get(k, 0.0) for k in known},
        )


def _check_native_frame(file: Path, verts: np.ndarray, heads: np.ndarray, names: list[str], vid: dict[str, int]):
    """Refuse a file whose body is not Y-up, facing +Z with its left on +X (the conversion assumes it)."""
    j = {n: heads[i] for i, n in enumerate(names)}
    ok = (j["head"][1] > j["pelvis"][1] and j["left_hip"][0] > j["right_hip"][0]
          and verts[vid["nose"], 2] > 0.5 * (verts[vid["lear"], 2] + verts[vid["rear"], 2]))
    if not ok:
        raise ConfigError(f"{PATH_KEY}: {file}: the body is not in SMPL-X's native frame "
                          "(+Y up, facing +Z, left on +X)")


def _sparse_weights(weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dense (V, J) lbs_weights -> the (V, K) strongest influences, K = the most any vertex has (<= 8)."""
    k = int(np.clip((weights > 1e-6).sum(1).max(), 1, MAX_INFLUENCES))
    idx = np.argsort(-weights, axis=1, kind="stable")[:, :k]
    return idx.astype(np.int64), np.take_along_axis(weights, idx, axis=1)


def _keypoint_regressors(V: int, names: list[str], vid: dict[str, int]) -> tuple[np.ndarray, np.ndarray]:
    """(60, V) and (60, J) rows: OpenPose-18, then 21 left-hand and 21 right-hand keypoints."""
    J = len(names)
    kp_v = np.zeros((NUM_BODY_KP + 2 * NUM_HAND_KP, V))
    kp_j = np.zeros((NUM_BODY_KP + 2 * NUM_HAND_KP, J))
    for k, (kind, name) in enumerate(OPENPOSE):
        if kind == "vertex":
            kp_v[k, vid[name]] = 1.0
        elif kind == "joint":
            kp_j[k, names.index(name)] = 1.0
        else:
            kp_j[k, names.index("left_shoulder")] = kp_j[k, names.index("right_shoulder")] = 0.5
    for h, side in enumerate(("left", "right")):
        base = NUM_BODY_KP + h * NUM_HAND_KP
        kp_j[base, names.index(f"{side}_wrist")] = 1.0
        for f, finger in enumerate(FINGERS):
            for i in (1, 2, 3):
                kp_j[base + 4 * f + i, names.index(f"{side}_{finger}{i}")] = 1.0
            kp_v[base + 4 * f + 4, vid[side[0] + finger]] = 1.0
    return kp_v, kp_j


def _part_labels(weights: np.ndarray, names: list[str]) -> np.ndarray:
    """(V,) PARTS index: the part whose joints hold more than half of a vertex's skinning weight."""
    labels = np.zeros(len(weights), dtype=np.int64)
    for part, joints in PART_JOINTS.items():
        share = weights[:, [names.index(n) for n in joints]].sum(1)
        labels[share > 0.5] = PARTS.index(part)
    return labels
