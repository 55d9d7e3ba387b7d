"""Motion files: BVH, SMPL-X / AMASS `.npz` and the project's JSON, and `load_motion` by name or file.

- BVH files and SMPL-X / AMASS `.npz` files: per-joint rotations relative to the source's rest
  pose, retargeted onto the body (`pfavatar.body.retarget`).
- The project's own JSON: `{"fps": 30, "frames": [Pose.to_json(joint names), ...]}`.
- `walk`: Anny's walk cycle (`pfavatar.body.walk`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from pfavatar.body import kinematics as kin
from pfavatar.body.model import Body
from pfavatar.body.motion import Motion
from pfavatar.body.retarget import match_joint, retarget_global
from pfavatar.body.walk import anny_walk
from pfavatar.body.world import UP
from pfavatar.errors import InputError


# ---------------------------------------------------------------- project JSON
def load_json_motion(path: Path, body: Body) -> Motion:
    try:
        data = json.loads(Path(path).read_text())
        frames = data["frames"]
        fps = float(data.get("fps", 30.0))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: not a pose sequence JSON ({{'fps', 'frames': [...]}}): {exc}") from None
    poses = []
    for i, f in enumerate(frames):
        unknown = [n for n in (f.get("rotvecs") or {}) if n not in body._index and n not in body.semantic]
        if unknown:
            raise InputError(f"{path}: frame {i} names joint {unknown[0]!r}, which body model {body.name} does not have")
        poses.append(body.make_pose(f.get("rotvecs") or {}, f.get("translation", (0.0, 0.0, 0.0))))
    return Motion(poses, fps, Path(path).stem)


# ---------------------------------------------------------------- BVH
@dataclass
class _BvhJoint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str]


def _parse_bvh(text: str, source: str):
    tokens = text.split()
    joints: list[_BvhJoint] = []
    stack: list[int] = []
    i = 0
    try:
        while tokens[i] != "MOTION":
            t = tokens[i]
            if t in ("ROOT", "JOINT"):
                joints.append(_BvhJoint(tokens[i + 1], stack[-1] if stack else -1, np.zeros(3), []))
                i += 2
            elif t == "End":
                joints.append(_BvhJoint("End Site", stack[-1], np.zeros(3), []))
                i += 2
            elif t == "{":
                stack.append(len(joints) - 1)
                i += 1
            elif t == "}":
                stack.pop()
                i += 1
            elif t == "OFFSET":
                joints[stack[-1]].offset = np.array([float(x) for x in tokens[i + 1 : i + 4]])
                i += 4
            elif t == "CHANNELS":
                n = int(tokens[i + 1])
                joints[stack[-1]].channels = tokens[i + 2 : i + 2 + n]
                i += 2 + n
            else:
                i += 1
        n_frames = int(tokens[i + 2])
        frame_time = float(tokens[i + 5])
        values = np.array([float(x) for x in tokens[i + 6 :]])
        width = sum(len(j.channels) for j in joints)
        values = values[: n_frames * width].reshape(n_frames, width)
    except (IndexError, ValueError) as exc:
        raise InputError(f"{source}: not a readable BVH file ({exc})") from None
    return joints, values, frame_time


def _euler(channels: list[str], values: np.ndarray) -> np.ndarray:
    """Rotation matrices (T, 3, 3) of BVH rotation channels in their listed order (intrinsic)."""
    R = np.broadcast_to(np.eye(3), (len(values), 3, 3)).copy()
    for k, ch in enumerate(channels):
        axis = {"Xrotation": 0, "Yrotation": 1, "Zrotation": 2}[ch]
        rv = np.zeros((len(values), 3))
        rv[:, axis] = np.radians(values[:, k])
        R = R @ kin.rotvec_to_matrix(torch.as_tensor(rv)).numpy()
    return R


def load_bvh(path: Path, body: Body) -> Motion:
    """A BVH file (+Y up, facing +Z, any length unit): rotations retargeted, root travel scaled to the body."""
    joints, values, frame_time = _parse_bvh(Path(path).read_text(errors="replace"), str(path))
    col, globals_, rest_dirs, names = 0, {}, {}, {}
    T = len(values)
    root_pos = np.zeros((T, 3))
    for j, jt in enumerate(joints):
        rot_ch = [c for c in jt.channels if c.endswith("rotation")]
        cols = {c: col + k for k, c in enumerate(jt.channels)}
        col += len(jt.channels)
        if jt.name == "End Site":
            continue
        local = _euler(rot_ch, values[:, [cols[c] for c in rot_ch]]) if rot_ch else np.broadcast_to(np.eye(3), (T, 3, 3))
        glob = globals_[jt.parent] @ local if jt.parent >= 0 else local
        globals_[j] = glob
        if jt.parent < 0 and all(f"{a}position" in cols for a in "XYZ"):
            root_pos = values[:, [cols[f"{a}position"] for a in "XYZ"]]
        target = match_joint(body, jt.name, str(path))
        if target is not None:
            names[j] = target
    for j, jt in enumerate(joints):  # rest direction of a limb segment (one child; not the root): towards that child
        kids = [k for k in joints if k.parent == j]
        if jt.parent >= 0 and j in names and len(kids) == 1 and np.linalg.norm(kids[0].offset) > 1e-9:
            rest_dirs[j] = kids[0].offset
    if not names:
        raise InputError(f"{path}: no joint of the BVH matches the {body.name} skeleton")
    # leg length in the file's units -> metres of this body
    hip = body.joint_index("l_hip")
    leg_body = float(body.joints[hip, 1] - body.joints[body.joint_index("l_ankle"), 1])
    chain = [j for j, n in names.items() if n in (body.joint_names[body.joint_index("l_knee")], body.joint_names[body.joint_index("l_ankle")])]
    leg_src = sum(float(np.linalg.norm(joints[j].offset)) for j in chain) or float(np.abs(root_pos[0, 1]) or 1.0)
    scale = leg_body / leg_src
    poses = []
    dirs = {names[j]: d for j, d in rest_dirs.items()}
    for t in range(T):  # root travel relative to the first frame (taken as standing at the canonical root)
        glob = {names[j]: globals_[j][t] for j in names}
        poses.append(retarget_global(body, glob, dirs, (root_pos[t] - root_pos[0]) * scale))
    return Motion(poses, 1.0 / frame_time if frame_time > 0 else 30.0, Path(path).stem)


# ---------------------------------------------------------------- SMPL-X / AMASS
AMASS_TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # AMASS is Z-up


def load_amass(path: Path, body: Body) -> Motion:
    """An AMASS / SMPL-X `.npz` (poses (T, 3 x joints) axis-angle, trans (T, 3), mocap_frame_rate) for the smplx body."""
    if body.name != "smplx":
        raise InputError(f"{path}: SMPL-X/AMASS motions need body.model: smplx (the body is {body.name})")
    try:
        data = np.load(path, allow_pickle=False)
        poses = np.asarray(data["poses"], np.float64)
        trans = np.asarray(data["trans"], np.float64) if "trans" in data else np.zeros((len(poses), 3))
        fps = float(data["mocap_frame_rate"]) if "mocap_frame_rate" in data else float(data.get("mocap_framerate", 30.0))
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(f"{path}: not an AMASS/SMPL-X motion npz ({exc})") from None
    from smplx.joint_names import JOINT_NAMES

    n = poses.shape[1] // 3
    J = len(body.joint_names)
    if n > J:
        extra = JOINT_NAMES[J] if J < len(JOINT_NAMES) else f"#{J}"
        raise InputError(f"{path}: {n} joints per frame, the {body.name} skeleton has {J}: joint {extra!r} does not fit")
    names = body.joint_names[:n]
    parents = body.parents
    rest_dirs: dict[str, np.ndarray] = {}  # SMPL-X rest is a T-pose: limbs along +-X, legs down, spine up
    for j, name in enumerate(names):
        kids = [k for k in range(n) if parents[k] == j]
        if kids:
            rest_dirs[name] = _smplx_rest_direction(name)
    frames = []
    for t in range(len(poses)):
        local = kin.rotvec_to_matrix(torch.as_tensor(poses[t].reshape(n, 3))).numpy()
        local[0] = AMASS_TO_WORLD @ local[0]
        glob = {}
        for j in range(n):
            glob[names[j]] = (glob[names[parents[j]]] @ local[j]) if j > 0 else local[0]
        frames.append(retarget_global(body, glob, rest_dirs, AMASS_TO_WORLD @ (trans[t] - trans[0] * np.array([1.0, 1.0, 0.0]))))
    return Motion(frames, fps, Path(path).stem)


def _smplx_rest_direction(name: str) -> np.ndarray:
    side = 1.0 if name.startswith("left") else -1.0
    if any(k in name for k in ("collar", "shoulder", "elbow", "wrist")) or "index" in name or "middle" in name \
            or "ring" in name or "pinky" in name or "thumb" in name:
        return np.array([side, 0.0, 0.0])
    if any(k in name for k in ("hip", "knee")):
        return np.array([0.0, -1.0, 0.0])
    if "ankle" in name or "foot" in name:
        return np.array([0.0, -0.3, 1.0])
    return UP.copy()


# ---------------------------------------------------------------- dispatch
def load_motion(spec: str, body: Body, fps: float = 30.0) -> Motion:
    """A motion by name (`walk`) or file (.bvh, .npz, .json)."""
    if spec == "walk":
        return anny_walk(body, fps)
    path = Path(spec)
    if not path.is_file():
        raise InputError(f"motion {spec!r}: not 'walk' and no such file")
    loaders = {".bvh": load_bvh, ".npz": load_amass, ".json": load_json_motion}
    if path.suffix.lower() not in loaders:
        raise InputError(f"{path}: unknown motion format (use .bvh, .npz (SMPL-X/AMASS) or .json)")
    return loaders[path.suffix.lower()](path, body)
