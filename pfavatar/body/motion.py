"""Motions: pose sequences for a body, from the formats a user has.

- `walk`: the walk cycle that ships with Anny (MPFB's `crappy_experimental_female`, 40 frames
  at Blender's 24 fps). It animates an IK rig: root, spine, neck and head rotations, plus foot
  and hand targets and foot rolls, each in its bone's rest frame (the bone frames come from
  MPFB's `default_no_toes` rig, shipped beside it). It is retargeted here: displacements are
  scaled by the body's leg and arm lengths, keyframes interpolated monotonically (PCHIP, close
  to Blender's auto-clamped Bezier), and legs and arms solved with analytic two-bone IK (knees
  bend forward, elbows backward), so any body model's skeleton can walk it.
- BVH files and SMPL-X / AMASS `.npz` files: per-joint rotations relative to the source's rest
  pose, retargeted by aligning each bone's rest direction with the canonical A-pose's
  (`retarget_global`); joints are matched by name (native, semantic or common aliases) and
  a joint the body does not have is an error naming it.
- The project's own JSON: `{"fps": 30, "frames": [Pose.to_json(joint names), ...]}`.

A `Motion` is a list of `Pose`s (rotations relative to the canonical pose in world axes, see
`pfavatar.body.kinematics`) at a frame rate.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from pfavatar.body import kinematics as kin
from pfavatar.body.model import Body, Pose, _rotation_between
from pfavatar.body.poses import hinge_axis
from pfavatar.body.world import FRONT, UP
from pfavatar.errors import InputError

BLENDER_FPS = 24.0
# world = ANNY_TO_WORLD @ Blender/Anny (Z up, facing -Y)
BLENDER_TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


@dataclass
class Motion:
    poses: list[Pose]
    fps: float
    name: str = ""

    def __post_init__(self):
        if not self.poses:
            raise InputError(f"motion {self.name!r} has no frames")
        if not 1.0 <= self.fps <= 240.0:
            raise InputError(f"motion {self.name!r}: fps {self.fps} outside [1, 240]")

    @property
    def duration(self) -> float:
        return len(self.poses) / self.fps

    def resampled(self, fps: float, seconds: float | None = None) -> "Motion":
        """The motion at `fps` (nearest source frame; looping when `seconds` is longer than the motion)."""
        n = max(1, round((seconds if seconds is not None else self.duration) * fps))
        idx = [int(i * self.fps / fps) for i in range(n)]
        poses = []
        n_src = len(self.poses)
        travel = (self.poses[-1].translation - self.poses[0].translation) * (n_src / max(1, n_src - 1))  # one full cycle
        travel[1] = 0.0  # loops continue forward, never upward
        for i in idx:
            loop, j = divmod(i, len(self.poses))
            p = self.poses[j]
            poses.append(Pose(p.rotvecs.clone(), p.translation + loop * travel))
        return Motion(poses, fps, self.name)

    def to_json(self, joint_names: list[str]) -> dict:
        return {"fps": self.fps, "frames": [p.to_json(joint_names) for p in self.poses]}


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


# ---------------------------------------------------------------- retargeting
def _orthonormal(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Frame whose first axis is a and second the part of b perpendicular to a."""
    a = a / np.linalg.norm(a)
    b = b - a * (a @ b)
    n = np.linalg.norm(b)
    if n < 1e-9:
        b = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        n = np.linalg.norm(b)
    b = b / n
    return np.stack([a, b, np.cross(a, b)], 1)


def _children(body: Body) -> dict[int, int]:
    """Each joint's main child (the one with the most descendants), for bone directions."""
    size = np.ones(body.num_joints, int)
    for j in range(body.num_joints - 1, 0, -1):
        size[body.parents[j]] += size[j]
    best: dict[int, int] = {}
    for j in range(1, body.num_joints):
        p = body.parents[j]
        if p not in best or size[j] > size[best[p]]:
            best[p] = j
    return best


def retarget_global(body: Body, source_global: dict[str, np.ndarray], source_rest_dirs: dict[str, np.ndarray],
                    translation: np.ndarray) -> Pose:
    """A pose from the source's per-joint GLOBAL rotations relative to its rest pose (world axes).

    Each matched joint's global rotation becomes R = Q C, where C turns the joint's bone
    direction in the canonical A-pose into the source's rest direction; unmatched joints
    follow their parent. Local rotations are then R_parent^T R (the kinematics convention)."""
    children = _children(body)
    glob = [np.eye(3)] * body.num_joints
    rot = np.zeros((body.num_joints, 3))
    for j in range(body.num_joints):
        name = body.joint_names[j]
        parent = glob[body.parents[j]] if j > 0 else np.eye(3)
        if name in source_global:
            C = np.eye(3)
            ours = (body.joints[children[j]] - body.joints[j]).double() if j in children else torch.zeros(3)
            if name in source_rest_dirs and float(ours.norm()) > 1e-6:
                C = _rotation_between(ours, torch.as_tensor(source_rest_dirs[name], dtype=torch.float64)).numpy()
            glob[j] = source_global[name] @ C
            rot[j] = kin.matrix_to_rotvec(torch.as_tensor(parent.T @ glob[j])).numpy()
        else:
            glob[j] = parent
    return Pose(torch.as_tensor(rot, dtype=torch.float32), torch.as_tensor(translation, dtype=torch.float32))


# Common skeleton names (Mixamo, CMU BVH, SMPL-X) -> semantic joints.
ALIASES = {
    "hips": "pelvis", "pelvis": "pelvis", "spine": "spine1", "spine1": "spine2", "spine2": "spine3", "spine3": "spine3",
    "chest": "spine2", "neck": "neck", "head": "head",
    "leftshoulder": "l_collar", "leftarm": "l_shoulder", "leftforearm": "l_elbow", "lefthand": "l_wrist",
    "rightshoulder": "r_collar", "rightarm": "r_shoulder", "rightforearm": "r_elbow", "righthand": "r_wrist",
    "leftupleg": "l_hip", "leftleg": "l_knee", "leftfoot": "l_ankle", "rightupleg": "r_hip", "rightleg": "r_knee", "rightfoot": "r_ankle",
    "leftcollar": "l_collar", "rightcollar": "r_collar", "lefthip": "l_hip", "righthip": "r_hip", "leftknee": "l_knee",
    "rightknee": "r_knee", "leftankle": "l_ankle", "rightankle": "r_ankle", "leftelbow": "l_elbow", "rightelbow": "r_elbow",
    "leftwrist": "l_wrist", "rightwrist": "r_wrist",
}
IGNORED = re.compile(r"(end|site|toe|finger|thumb|index|middle|ring|pinky|jaw|eye|nub|top)", re.IGNORECASE)


def match_joint(body: Body, name: str, source: str) -> str | None:
    """The body's native joint name for a source joint; None for joints a body may lack (fingers, toes, eyes);
    any other unknown joint is an error naming it."""
    if name in body._index:
        return name
    key = re.sub(r"[^a-z0-9]", "", name.lower().split(":")[-1])
    semantic = name if name in body.semantic else ALIASES.get(key)
    if semantic is not None:
        return body.joint_names[body.joint_index(semantic)]
    if IGNORED.search(name):
        return None
    raise InputError(f"{source}: joint {name!r} does not fit the {body.name} skeleton (no joint of that name or alias)")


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


# ---------------------------------------------------------------- Anny's walk cycle
def _anny_data() -> Path:
    from anny.paths import get_anny_root_dir

    return Path(get_anny_root_dir()) / "data" / "mpfb2"


def blender_bone_frame(head: np.ndarray, tail: np.ndarray, roll: float) -> np.ndarray:
    """A Blender bone's rest orientation (columns = its local X, Y (along the bone), Z axes), as
    Blender's vec_roll_to_mat3 builds it."""
    y = (tail - head) / np.linalg.norm(tail - head)
    x, yy, z = y
    theta = 1.0 + yy
    if theta > 1e-6:
        bMatrix = np.array([[1 - x * x / theta, -x, -x * z / theta], [x, yy, z], [-x * z / theta, -z, 1 - z * z / theta]]).T
    else:
        bMatrix = np.diag([-1.0, -1.0, 1.0])
    c, s = math.cos(roll), math.sin(roll)
    rMatrix = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]]).T
    return bMatrix @ rMatrix


def _blender_euler(v) -> np.ndarray:
    """Blender's XYZ Euler (R = Rz Ry Rx)."""
    rx, ry, rz = (kin.rotvec_to_matrix(torch.tensor(a, dtype=torch.float64)).numpy()
                  for a in ([v[0], 0, 0], [0, v[1], 0], [0, 0, v[2]]))
    return rz @ ry @ rx


def _curves(channel: dict, name: str):
    """PCHIP curve of one bone channel over its keyframes."""
    from scipy.interpolate import PchipInterpolator

    frames = sorted(int(f) for f, c in channel.items() if name in c)
    if not frames:
        return None
    vals = np.array([channel[str(f)][name]["values"] for f in frames], np.float64)
    if len(frames) == 1:
        return lambda t: vals[0]
    return PchipInterpolator(np.array(frames, np.float64), vals, extrapolate=True)


def _two_bone(body: Body, pose: Pose, top: str, mid: str, end: str, target: np.ndarray, pole: np.ndarray) -> None:
    """Set `top`'s rotation and `mid`'s hinge flexion so that `end` reaches `target`, `mid` bent towards `pole`."""
    a, b, c = (body.joint_index(n) for n in (top, mid, end))
    G = body.transforms(pose).double().numpy()
    P = G[body.parents[a], :3, :3]
    A, B, C = (body.joints[i].double().numpy() for i in (a, b, c))
    pa = G[a, :3, :3] @ A + G[a, :3, 3]
    L1, L2 = np.linalg.norm(B - A), np.linalg.norm(C - B)
    d = np.clip(np.linalg.norm(target - pa), abs(L1 - L2) + 1e-4, (L1 + L2) * 0.999)
    theta0 = math.acos(np.clip((A - B) @ (C - B) / (L1 * L2), -1, 1))
    theta = math.acos(np.clip((L1 * L1 + L2 * L2 - d * d) / (2 * L1 * L2), -1, 1))
    axis = hinge_axis(body, mid)
    flex = max(0.0, theta0 - theta)
    pose.rotvecs[b] = torch.as_tensor(axis * flex, dtype=torch.float32)
    Rk = kin.rotvec_to_matrix(torch.as_tensor(axis * flex)).numpy()
    c_flexed = B + Rk @ (C - B)
    s = c_flexed - A
    k = (B - A)
    u = P.T @ (target - pa)
    R = _orthonormal(u, P.T @ pole) @ _orthonormal(s, k).T
    pose.rotvecs[a] = kin.matrix_to_rotvec(torch.as_tensor(R)).float()


def anny_walk(body: Body, fps: float = BLENDER_FPS) -> Motion:
    """One cycle of Anny's walk (see the module docstring), retargeted to `body`."""
    root = _anny_data()
    walk = json.loads((root / "walkcycles" / "crappy_experimental_female.json").read_text())
    rig = json.loads((root / "rigs" / "standard" / f"rig.{walk['metadata']['rig']}.json").read_text())
    anim = walk["animation_data"]

    def frame(bone: str) -> np.ndarray:
        r = rig[bone]
        return blender_bone_frame(np.array(r["head"]["default_position"]), np.array(r["tail"]["default_position"]), r["roll"])

    def rest(bone: str) -> np.ndarray:
        return np.array(rig[bone]["head"]["default_position"])

    W = BLENDER_TO_WORLD
    j = {n: body.joints[body.joint_index(n)].double().numpy() for n in ("l_hip", "l_ankle", "l_shoulder", "l_wrist", "pelvis")}
    j |= {n: body.joints[body.joint_index(n)].double().numpy() for n in ("r_hip", "r_ankle", "r_shoulder", "r_wrist")}
    leg = (np.linalg.norm(j["l_hip"] - j["l_ankle"]) / walk["metadata"]["leg_length"])
    arm = (np.linalg.norm(j["l_shoulder"] - j["l_wrist"]) / walk["metadata"]["arm_length"])
    rotations = [b for b in ("root", "spine05", "spine04", "spine03", "spine02", "spine01", "neck01", "head", "clavicle.L", "clavicle.R")
                 if b in anim and b in body._index]
    curves = {b: _curves(anim[b], "rotation_euler") for b in rotations}
    loc = {b: _curves(anim[b], "location") for b in ("root", "left_foot_ik", "right_foot_ik", "left_hand_ik", "right_hand_ik")}
    roll = {b: _curves(anim[b], "rotation_euler") for b in ("left_foot_ik", "right_foot_ik")}
    frames = sorted({int(f) for b in anim.values() for f in b})
    first, last = frames[0], frames[-1]
    n = max(2, round((last - first) / BLENDER_FPS * fps))
    poses = []
    for i in range(n):
        t = first + (last - first) * i / n
        pose = body.zero_pose()
        for b in rotations:
            F = frame(b)
            pose.rotvecs[body.joint_index(b)] = torch.as_tensor(kin.matrix_to_rotvec(torch.as_tensor(
                W @ F @ _blender_euler(curves[b](t)) @ F.T @ W.T)).numpy(), dtype=torch.float32)
        pose.translation = torch.as_tensor(W @ frame("root") @ loc["root"](t) * leg, dtype=torch.float32)
        G = body.transforms(pose).double().numpy()
        forward = G[0, :3, :3] @ FRONT
        for side, s, foot, hand in (("l", "L", "left_foot_ik", "left_hand_ik"), ("r", "R", "right_foot_ik", "right_hand_ik")):
            ankle = j[f"{side}_ankle"] + W @ frame(f"foot.{s}") @ loc[foot](t) * leg
            _two_bone(body, pose, f"{side}_hip", f"{side}_knee", f"{side}_ankle", ankle, forward)
            # hand targets ride with the root: rest wrist + offset, relative to the rest shoulder, scaled, then rooted
            off = W @ (rest(f"wrist.{s}") + frame(f"wrist.{s}") @ loc[hand](t) - rest(f"upperarm01.{s}")) * arm
            wrist = G[0, :3, :3] @ (j[f"{side}_shoulder"] + off) + G[0, :3, 3]
            _two_bone(body, pose, f"{side}_shoulder", f"{side}_elbow", f"{side}_wrist", wrist, -forward)
            Gs = body.transforms(pose).double().numpy()
            knee = body.joint_index(f"{side}_knee")
            F = frame(f"foot.{s}")
            want = W @ F @ _blender_euler(roll[foot](t)) @ F.T @ W.T
            pose.rotvecs[body.joint_index(f"{side}_ankle")] = kin.matrix_to_rotvec(
                torch.as_tensor(Gs[knee, :3, :3].T @ want)).float()
        poses.append(pose)
    for p in poses:  # the stance foot on the ground in every frame (the rig's bone frames are approximate)
        p.translation[1] -= float(body.pose(p).vertices[:, 1].min())
    return Motion(poses, fps, "walk")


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
