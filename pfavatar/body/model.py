"""The body-model interface every later stage uses: a `Body` in canonical A-pose space.

A backend (`BodyModel`: Anny by default, SMPL-X optionally) only has to describe its rest
mesh in the world frame (`RestBody`: vertices, faces, joint heads, parents, sparse skinning
weights, keypoint regressors, part labels, optional UVs, and names for the shared semantic
joints). Everything else is written once here, for all models:

- the canonical A-pose (arms `arm_angle_deg` below horizontal, legs `leg_angle_deg` apart,
  elbows and knees straight), feet on y = 0, root at x = z = 0 (see `pfavatar.body.world`);
- posing: `Pose` rotations are relative to the canonical pose, in world-aligned axes
  (`pfavatar.body.kinematics`), so poses mean the same thing for every model;
- forward and inverse LBS, OpenPose-18 and 2 x 21 hand keypoints regressed from the posed
  mesh, part labels and part submeshes (head, face, hands, feet).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np
import torch
from scipy.spatial import cKDTree

from pfavatar.body import kinematics as kin
from pfavatar.body.a_pose import a_pose_rotvecs

PARTS = ("body", "head", "left_hand", "right_hand", "left_foot", "right_foot")
# "face" is the front of "head" (in front of the ears); it is a region, not a label.
REGIONS = PARTS + ("face", "hands", "feet")

# Semantic joints shared by all backends (left = the body's left, +X in the canonical pose).
SEMANTIC_JOINTS = (
    "pelvis", "spine1", "spine2", "spine3", "neck", "head",
    "l_collar", "l_shoulder", "l_elbow", "l_wrist", "r_collar", "r_shoulder", "r_elbow", "r_wrist",
    "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle", "l_hand_tip", "r_hand_tip",
)
NUM_BODY_KP = 18
NUM_HAND_KP = 21


@dataclass(frozen=True)
class CanonicalPose:
    """Shape of the canonical pose: the A-pose distillation happens in."""

    arm_angle_deg: float = 45.0  # upper and lower arms this far below horizontal, in the frontal plane
    leg_angle_deg: float = 5.0  # each leg this far from vertical, outwards
    straighten: bool = True  # straight elbows, knees and wrists (else keep the model's rest bends)

    def __post_init__(self):
        if not 0.0 <= self.arm_angle_deg <= 90.0:
            raise ValueError(f"arm_angle_deg must be in [0, 90], got {self.arm_angle_deg}")
        if not 0.0 <= self.leg_angle_deg <= 30.0:
            raise ValueError(f"leg_angle_deg must be in [0, 30], got {self.leg_angle_deg}")


@dataclass
class RestBody:
    """What a backend provides: its rest pose in WORLD coordinates (metres, +Y up, facing +Z).

    Keypoints are linear in the mesh: keypoint = kp_vertex @ vertices + kp_joint @ joint heads,
    rows = 18 OpenPose body keypoints then 21 left-hand then 21 right-hand ones; `kp_valid`
    says which rows the model has (no fingers -> hand rows invalid).
    """

    name: str
    vertices: np.ndarray  # (V, 3)
    faces: np.ndarray  # (F, 3) int, counter-clockwise seen from outside
    joint_names: list[str]
    parents: list[int]  # parents[0] = -1, parents[j] < j
    heads: np.ndarray  # (J, 3) joint heads (rotation centres)
    skin_indices: np.ndarray  # (V, K) int joint indices
    skin_weights: np.ndarray  # (V, K) weights summing to 1
    kp_vertex: np.ndarray  # (60, V)
    kp_joint: np.ndarray  # (60, J)
    kp_valid: np.ndarray  # (60,) bool
    part_labels: np.ndarray  # (V,) int index into PARTS
    semantic: dict[str, str]  # SEMANTIC_JOINTS name -> joint name
    shape: dict[str, float] = field(default_factory=dict)  # the shape parameters used
    uv: np.ndarray | None = None  # (T, 2) texture coordinates, origin bottom-left
    uv_faces: np.ndarray | None = None  # (F, 3) indices into uv
    extra_regions: dict[str, np.ndarray] = field(default_factory=dict)  # model-specific (V,) bool regions


class BodyModel(abc.ABC):
    """A parametric body model backend: shape parameters -> `RestBody`."""

    name: str = "abstract"

    @abc.abstractmethod
    def shape_names(self) -> list[str]:
        """Names of the shape parameters (e.g. Anny's phenotypes), each in [0, 1] unless noted."""

    def shape_range(self, name: str) -> tuple[float, float]:
        """Admissible range of a shape parameter (fits clamp to it)."""
        return (0.0, 1.0)

    def stature_parameter(self) -> str:
        """The shape parameter that sets the stature most directly (held to a given height)."""
        return self.shape_names()[0]

    def girth_parameter(self) -> str | None:
        """The shape parameter that sets the body's width at a given stature (fitted to the masks' area), if any."""
        return None

    def typical_shape(self, class_word: str = "") -> dict[str, float]:
        """Where a shape fit starts, for parameters the user did not set: a typical adult
        (of the subject's class word, e.g. "woman", where the model has a gender parameter)."""
        return {}

    @abc.abstractmethod
    def rest(self, shape: dict[str, float] | None = None) -> RestBody:
        """The rest body for these shape parameters (unknown names raise ValueError)."""

    def build(self, shape: dict[str, float] | None = None, canonical: CanonicalPose = CanonicalPose()) -> "Body":
        return Body(self.rest(shape), canonical)


@dataclass
class Pose:
    """Per-joint axis-angle (J, 3) relative to the canonical pose in world axes, + root translation."""

    rotvecs: torch.Tensor
    translation: torch.Tensor

    def to_json(self, joint_names: list[str]) -> dict:
        return {
            "translation": [round(float(v), 6) for v in self.translation],
            "rotvecs": {n: [round(float(v), 6) for v in r] for n, r in zip(joint_names, self.rotvecs) if r.abs().max() > 0},
        }

    @classmethod
    def from_json(cls, d: dict, joint_names: list[str]) -> "Pose":
        rot = torch.zeros(len(joint_names), 3)
        index = {n: i for i, n in enumerate(joint_names)}
        for name, r in d.get("rotvecs", {}).items():
            if name not in index:
                raise ValueError(f"pose names unknown joint {name!r}")
            rot[index[name]] = torch.tensor(r, dtype=torch.float32)
        return cls(rot, torch.tensor(d.get("translation", [0.0, 0.0, 0.0]), dtype=torch.float32))


@dataclass
class PosedBody:
    """A body in a pose: world-space mesh, joints and the transforms that put it there."""

    vertices: torch.Tensor  # (V, 3)
    joints: torch.Tensor  # (J, 3) posed joint heads
    transforms: torch.Tensor  # (J, 4, 4) canonical -> posed, per joint
    vertex_transforms: torch.Tensor  # (V, 4, 4) blended, canonical -> posed, per vertex


class Body:
    """One subject's body (fixed shape) in canonical A-pose space, with posing and keypoints."""

    def __init__(self, rest: RestBody, canonical: CanonicalPose = CanonicalPose()):
        self.name = rest.name
        self.shape = dict(rest.shape)
        self.canonical_pose = canonical
        self.faces = torch.as_tensor(np.asarray(rest.faces), dtype=torch.long)
        self.joint_names = list(rest.joint_names)
        self.parents = [int(p) for p in rest.parents]
        if self.parents[0] >= 0 or any(p >= j for j, p in enumerate(self.parents) if j > 0):
            raise ValueError("parents must list the root first and every parent before its children")
        self._index = {n: i for i, n in enumerate(self.joint_names)}
        self.semantic = {k: self._index[v] for k, v in rest.semantic.items()}
        self.skin_indices = torch.as_tensor(np.asarray(rest.skin_indices), dtype=torch.long)
        w = torch.as_tensor(np.asarray(rest.skin_weights), dtype=torch.float32)
        self.skin_weights = w / w.sum(-1, keepdim=True)
        self.kp_vertex = torch.as_tensor(np.asarray(rest.kp_vertex), dtype=torch.float32)
        self.kp_joint = torch.as_tensor(np.asarray(rest.kp_joint), dtype=torch.float32)
        self.kp_valid = torch.as_tensor(np.asarray(rest.kp_valid), dtype=torch.bool)
        self.part_labels = torch.as_tensor(np.asarray(rest.part_labels), dtype=torch.long)
        self.uv = None if rest.uv is None else torch.as_tensor(np.asarray(rest.uv), dtype=torch.float32)
        self.uv_faces = None if rest.uv_faces is None else torch.as_tensor(np.asarray(rest.uv_faces), dtype=torch.long)
        self.extra_regions = {k: torch.as_tensor(np.asarray(v), dtype=torch.bool) for k, v in rest.extra_regions.items()}
        self.has_fingers = bool(self.kp_valid[NUM_BODY_KP:].all())

        # Rest -> canonical A-pose with the shared FK, then ground the feet and centre the root.
        self.joints = torch.as_tensor(np.asarray(rest.heads), dtype=torch.float32)
        self.vertices = torch.as_tensor(np.asarray(rest.vertices), dtype=torch.float32)
        to_canonical = a_pose_rotvecs(self, canonical)
        posed = self.pose(Pose(to_canonical, torch.zeros(3)))
        shift = torch.zeros(3)
        shift[1] = -posed.vertices[:, 1].min()
        shift[0], shift[2] = -posed.joints[0, 0], -posed.joints[0, 2]
        self.vertices = posed.vertices + shift
        self.joints = posed.joints + shift
        self._tree: cKDTree | None = None
        self._anchors: tuple[torch.Tensor, torch.Tensor] | None = None

    # ---- names and poses ----
    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    def joint_index(self, name: str) -> int:
        """Index of a semantic joint (see SEMANTIC_JOINTS) or of a native joint name."""
        if name in self.semantic:
            return self.semantic[name]
        if name in self._index:
            return self._index[name]
        raise KeyError(f"unknown joint {name!r} for body model {self.name}")

    def zero_pose(self) -> Pose:
        """The canonical pose itself."""
        return Pose(torch.zeros(self.num_joints, 3), torch.zeros(3))

    def make_pose(self, rotations: dict[str, "np.ndarray | list[float]"], translation=(0.0, 0.0, 0.0)) -> Pose:
        """A pose from {joint name (semantic or native): axis-angle in world axes (radians)}."""
        pose = self.zero_pose()
        for name, r in rotations.items():
            pose.rotvecs[self.joint_index(name)] = torch.as_tensor(np.asarray(r, dtype=np.float32))
        pose.translation = torch.as_tensor(np.asarray(translation, dtype=np.float32))
        return pose

    # ---- skinning ----
    def transforms(self, pose: Pose) -> torch.Tensor:
        """(J, 4, 4) canonical -> posed transforms."""
        return kin.forward_kinematics(pose.rotvecs[None].float(), pose.translation[None].float(), self.joints, self.parents)[0]

    def pose(self, pose: Pose) -> PosedBody:
        G = self.transforms(pose)
        T = kin.blend_transforms(G[None], self.skin_indices, self.skin_weights)[0]
        verts = kin.apply_transforms(T[None], self.vertices)[0]
        joints = (G[:, :3, :3] @ self.joints[..., None])[..., 0] + G[:, :3, 3]
        return PosedBody(verts, joints, G, T)

    def skinning_at(self, points: torch.Tensor, vertices: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Skinning (indices, weights) of arbitrary points: those of the nearest vertex of `vertices`
        (default: the canonical mesh). Used to move NeRF samples between spaces."""
        if vertices is None:
            tree = self._canonical_tree()
        else:
            tree = cKDTree(vertices.detach().cpu().numpy())
        _, nearest = tree.query(np.asarray(points.detach().cpu().numpy(), dtype=np.float64))
        nearest = torch.as_tensor(nearest, dtype=torch.long)
        return self.skin_indices[nearest], self.skin_weights[nearest]

    def lbs(self, points: torch.Tensor, pose: Pose, skinning=None) -> torch.Tensor:
        """Canonical points (N, 3) -> posed. Skinning defaults to the nearest canonical vertex's."""
        idx, w = skinning if skinning is not None else self.skinning_at(points)
        T = kin.blend_transforms(self.transforms(pose)[None], idx, w)[0]
        return kin.apply_transforms(T[None], points.float())[0]

    def inverse_lbs(self, points: torch.Tensor, pose: Pose, skinning=None, posed: PosedBody | None = None) -> torch.Tensor:
        """Posed points (N, 3) -> canonical. Skinning defaults to the nearest POSED vertex's."""
        if skinning is None:
            posed = posed if posed is not None else self.pose(pose)
            skinning = self.skinning_at(points, posed.vertices)
        idx, w = skinning
        T = kin.blend_transforms(self.transforms(pose)[None], idx, w)[0]
        return kin.apply_transforms(kin.invert_transforms(T)[None], points.float())[0]

    # ---- keypoints ----
    def keypoints(self, posed: PosedBody | None = None) -> tuple[torch.Tensor, torch.Tensor | None]:
        """World keypoints: OpenPose-18 body (18, 3) and hands (2, 21, 3) [left, right] or None."""
        verts = self.vertices if posed is None else posed.vertices
        joints = self.joints if posed is None else posed.joints
        kp = self.kp_vertex @ verts + self.kp_joint @ joints
        hands = kp[NUM_BODY_KP:].reshape(2, NUM_HAND_KP, 3) if self.has_fingers else None
        return kp[:NUM_BODY_KP], hands

    def keypoint_anchors(self, margin: float = 0.03, max_anchors: int = 64) -> tuple[torch.Tensor, torch.Tensor]:
        """Surface vertices that stand for each keypoint (18 [+ 42]): those within the keypoint's
        depth inside its limb + `margin` (at most `max_anchors` nearest). A keypoint is visible
        when enough of its anchors are (`pfavatar.body.skeleton`). Returns (idx (K, A), valid (K, A))."""
        if self._anchors is None:
            kp, hands = self.keypoints()
            pts = (kp if hands is None else torch.cat([kp, hands.reshape(-1, 3)])).numpy()
            tree = self._canonical_tree()
            depth, _ = tree.query(pts)
            dist, idx = tree.query(pts, k=max_anchors)
            valid = dist <= (depth + margin)[:, None]
            valid[:, 0] = True
            self._anchors = (torch.as_tensor(np.minimum(idx, len(self.vertices) - 1)), torch.as_tensor(valid))
        return self._anchors

    def _canonical_tree(self) -> cKDTree:
        if self._tree is None:
            self._tree = cKDTree(self.vertices.numpy())
        return self._tree

    # ---- parts ----
    def region_mask(self, region: str) -> torch.Tensor:
        """(V,) bool mask of a region: a PARTS label, "face", "hands", "feet", or a model extra."""
        if region in PARTS:
            return self.part_labels == PARTS.index(region)
        if region == "hands":
            return self.region_mask("left_hand") | self.region_mask("right_hand")
        if region == "feet":
            return self.region_mask("left_foot") | self.region_mask("right_foot")
        if region == "face":
            body, _ = self.keypoints()
            ears_z = body[16:18, 2].mean()
            return self.region_mask("head") & (self.vertices[:, 2] > ears_z) & (self.vertices[:, 1] < body[14:16, 1].mean() + 0.06)
        if region in self.extra_regions:
            return self.extra_regions[region]
        raise KeyError(f"unknown region {region!r}; known: {REGIONS + tuple(self.extra_regions)}")

    def part_mesh(self, region: str, vertices: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Submesh (vertices (n, 3), faces (m, 3)) of the faces whose three vertices are in `region`
        (canonical unless posed `vertices` are given). For L_geo on hands and face."""
        mask = self.region_mask(region)
        keep = mask[self.faces].all(dim=1)
        faces = self.faces[keep]
        used = torch.unique(faces)
        remap = torch.full((len(self.vertices),), -1, dtype=torch.long)
        remap[used] = torch.arange(len(used))
        verts = (self.vertices if vertices is None else vertices)[used]
        return verts, remap[faces]

    @property
    def stature(self) -> float:
        """Crown-to-sole height in the canonical pose (m): the feet are grounded at y = 0."""
        return float(self.vertices[:, 1].max())

    def to_json(self) -> dict:
        """What identifies this body (for manifests and ground truth)."""
        return {"model": self.name, "shape": self.shape, "canonical": {
            "arm_angle_deg": self.canonical_pose.arm_angle_deg, "leg_angle_deg": self.canonical_pose.leg_angle_deg,
            "straighten": self.canonical_pose.straighten}}
