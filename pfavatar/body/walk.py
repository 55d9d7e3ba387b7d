"""The walk cycle that ships with Anny, retargeted to any body.

MPFB's `crappy_experimental_female`, 40 frames at Blender's 24 fps. It animates an IK rig: root,
spine, neck and head rotations, plus foot and hand targets and foot rolls, each in its bone's rest
frame (the bone frames come from MPFB's `default_no_toes` rig, shipped beside it). It is retargeted
here: displacements are scaled by the body's leg and arm lengths, keyframes interpolated
monotonically (PCHIP, close to Blender's auto-clamped Bezier), and legs and arms solved with
analytic two-bone IK (knees bend forward, elbows backward), so any body model's skeleton can walk it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import torch

from pfavatar.body import kinematics as kin
from pfavatar.body.model import Body, Pose
from pfavatar.body.motion import Motion
from pfavatar.body.poses import hinge_axis
from pfavatar.body.retarget import orthonormal
from pfavatar.body.world import FRONT

BLENDER_FPS = 24.0
# world = ANNY_TO_WORLD @ Blender/Anny (Z up, facing -Y)
BLENDER_TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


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
    R = orthonormal(u, P.T @ pole) @ orthonormal(s, k).T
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
