"""The body as the album fit sees it: differentiable in pose and (linearised) shape, with the
joints' anatomy built in.

Monocular keypoints leave each limb's depth ambiguous: an elbow bent forward or backward, a
spine twisted one way while the pelvis turns the other, project alike. Each fitted pose
therefore pays for leaving human anatomy: ball joints for leaving their ranges
(`poses.BALL_LIMITS`, widened by a margin), elbows for bending backward and knees for bending
forward or sideways (the direction the forearm or shin folds, in the parent's frame; an
elbow's sideways bend is the upper arm's twist, as in a hand on the hip). So the photo's depth
cues and the silhouette decide within plausible poses instead of between mirror images.

The shape enters through a local linearisation of the body model (finite differences of the
canonical vertices, joints and keypoints per shape parameter), rebuilt around the new shape
after each refinement round: exact to first order and cheap, for any backend. Joints that are
not fitted keep the canonical rotation, so their transform equals their parent's: skinning
weights are collapsed onto the fitted joints and their ancestors, which is exact and keeps
the kinematic chain short.
"""

from __future__ import annotations

import numpy as np
import torch

from pfavatar.body import kinematics as kin
from pfavatar.body.model import NUM_BODY_KP, Body, BodyModel, Pose
from pfavatar.body.poses import BALL_LIMITS, mirrored_name
from pfavatar.body.world import FRONT, LEFT

# Joints whose rotations are fitted (semantic names, see pfavatar.body.model.SEMANTIC_JOINTS).
# The pelvis is left out: its rotation is the camera's.
FIT_JOINTS = (
    "spine1", "spine2", "spine3", "neck", "head", "l_collar", "l_shoulder", "l_elbow", "l_wrist",
    "r_collar", "r_shoulder", "r_elbow", "r_wrist", "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle",
)
HINGES = tuple(n for n in FIT_JOINTS if n.endswith(("elbow", "knee")))
SPINE = ("spine1", "spine2", "spine3")  # between the pelvis (the camera's rotation) and the chest
BALLS = tuple(n for n in FIT_JOINTS if n not in HINGES)


def ball_box(name: str) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of a ball joint's rotation vector components (radians): the anatomical Euler
    ranges of `poses.BALL_LIMITS`, mirrored for the right side. Rotation vectors equal the
    Euler angles to first order, which is all a soft limit needs."""
    lim = np.radians(np.array(BALL_LIMITS[_left(name)], dtype=np.float64))
    if name.startswith("r_"):
        lim[1:] = -lim[1:, ::-1]
    return lim[:, 0], lim[:, 1]


def _left(name: str) -> str:
    """The name the limit tables use: the left side's, or the central joint's own."""
    return mirrored_name(name) if name.startswith("r_") else name


def gm(r2: torch.Tensor, scale: float | torch.Tensor) -> torch.Tensor:
    """Geman-McClure of squared residuals r2, scaled so it behaves like r2 near zero."""
    s2 = scale * scale
    return r2 * s2 / (r2 + s2)


class FitRig:
    """The body reduced to what the fit needs. A pose is (B, len(FIT_JOINTS), 3) rotation vectors
    relative to the canonical pose, flattened."""

    num_params = 3 * len(FIT_JOINTS)

    def __init__(self, model: BodyModel | None, body: Body, names: list[str], shape_step: float, vertex_idx: np.ndarray):
        """`model` builds the shape linearisation's neighbours: only needed with shape `names`."""
        self.body, self.names = body, names
        fit_idx = [body.joint_index(n) for n in FIT_JOINTS]
        keep = set(fit_idx)
        for j in list(keep):
            while body.parents[j] >= 0:
                j = body.parents[j]
                keep.add(j)
        self.sub = sorted(keep)
        remap = {j: i for i, j in enumerate(self.sub)}
        self.parents = [remap[body.parents[j]] if body.parents[j] >= 0 else -1 for j in self.sub]
        self.fit_slots = torch.tensor([remap[j] for j in fit_idx])
        self.ball_slots = torch.tensor([FIT_JOINTS.index(n) for n in BALLS])
        self.hinge_slots = torch.tensor([FIT_JOINTS.index(n) for n in HINGES])
        self.spine_slots = torch.tensor([FIT_JOINTS.index(n) for n in SPINE])
        boxes = [ball_box(n) for n in BALLS]
        self.lo = torch.tensor(np.stack([b[0] for b in boxes]), dtype=torch.float64)
        self.hi = torch.tensor(np.stack([b[1] for b in boxes]), dtype=torch.float64)
        child = [body.joint_index(n.replace("elbow", "wrist").replace("knee", "ankle")) for n in HINGES]
        limb = (body.joints[child] - body.joints[[body.joint_index(n) for n in HINGES]]).double()
        self.limbs = limb / limb.norm(dim=-1, keepdim=True)  # canonical forearm and shin directions
        self.is_elbow = torch.tensor([n.endswith("elbow") for n in HINGES])
        self.front, self.left = (torch.as_tensor(a, dtype=torch.float64) for a in (FRONT, LEFT))
        collapse = []  # each joint -> its nearest kept ancestor (itself when kept)
        for j in range(body.num_joints):
            a = j
            while a not in keep:
                a = body.parents[a]
            collapse.append(remap[a])
        collapse = torch.tensor(collapse)
        J, S = body.num_joints, len(self.sub)
        dense = torch.zeros(len(body.vertices), J).scatter_add_(1, body.skin_indices, body.skin_weights)
        to_sub = torch.zeros(J, S).index_put_((torch.arange(J), collapse), torch.ones(J), accumulate=True)
        kpv, kpj = body.kp_vertex[:NUM_BODY_KP], body.kp_joint[:NUM_BODY_KP]
        A_kp = (kpv @ dense + kpj) @ to_sub
        self.A_kp = (A_kp / A_kp.sum(1, keepdim=True).clamp(min=1e-8)).double()
        self.vidx = torch.as_tensor(vertex_idx)
        self.A_v = (dense[self.vidx] @ to_sub).double()
        y = body.vertices[:, 1]
        self.ends = torch.stack([y.argmax(), y.argmin()])  # crown and sole vertices
        # linearisation around the current shape: value + J @ delta
        geo = self._geometry(body)
        grads = []
        for n in names:
            s = dict(body.shape)
            step = shape_step if s[n] + shape_step <= 1.0 else -shape_step
            s[n] = s[n] + step
            g = self._geometry(model.build(s, body.canonical_pose))
            grads.append([(gi - g0) / step for gi, g0 in zip(g, geo)])
        self.geo = geo
        self.jac = [torch.stack([g[k] for g in grads]) if grads else None for k in range(len(geo))]  # (P, N, 3) each

    def _geometry(self, body: Body) -> list[torch.Tensor]:
        kp, _ = body.keypoints()
        return [body.vertices[self.vidx].double(), body.joints[self.sub].double(), kp.double(),
                body.vertices[self.ends].double()]

    def stature(self, delta: torch.Tensor | None) -> torch.Tensor:
        """Crown-to-sole height of the linearised canonical body."""
        ends = self.canonical(delta)[3]
        return ends[0, 1] - ends[1, 1]

    def canonical(self, delta: torch.Tensor | None) -> list[torch.Tensor]:
        if delta is None or self.jac[0] is None:
            return self.geo
        return [g + torch.einsum("p,pnc->nc", delta, j) for g, j in zip(self.geo, self.jac)]

    def limit_excess(self, params: torch.Tensor, margin: float) -> torch.Tensor:
        """(B,) squared excess (radians^2, or sines for the bends) of each pose over human anatomy,
        every limit widened by `margin` radians."""
        rot = params.view(params.shape[0], -1, 3)
        ball = rot[:, self.ball_slots]
        over = torch.relu(ball - self.hi - margin) + torch.relu(self.lo - margin - ball)
        d = self.limbs.to(params.dtype)
        v = (kin.rotvec_to_matrix(rot[:, self.hinge_slots]) @ d[..., None])[..., 0]
        bend = v - (v * d).sum(-1, keepdim=True) * d  # which way the forearm or shin folds, sin(angle) long
        front = bend @ self.front.to(params.dtype)
        side = bend @ self.left.to(params.dtype)
        slack = float(np.sin(margin))
        wrong = torch.where(self.is_elbow, torch.relu(-front - slack), torch.relu(front - slack) + torch.relu(side.abs() - slack))
        return over.square().sum((1, 2)) + wrong.square().sum(1)

    def joint_transforms(self, params: torch.Tensor, delta: torch.Tensor | None = None) -> torch.Tensor:
        """Pose parameters (B, num_params) -> the kept joints' canonical -> posed transforms (B, len(sub), 4, 4)."""
        heads = self.canonical(delta)[1]
        B = params.shape[0]
        rot = torch.zeros(B, len(self.sub), 3, dtype=params.dtype).index_copy(1, self.fit_slots, params.view(B, -1, 3))
        return kin.forward_kinematics(rot, torch.zeros(B, 3, dtype=params.dtype), heads, self.parents)

    def joint_rotation(self, transforms: torch.Tensor, name: str) -> torch.Tensor:
        """(B, 3, 3) the canonical -> posed rotation of fitted joint `name` (world axes) in
        `joint_transforms`' output (B, len(sub), 4, 4)."""
        return transforms[:, int(self.fit_slots[FIT_JOINTS.index(name)]), :3, :3]

    def spine_twist(self, params: torch.Tensor) -> torch.Tensor:
        """(B,) the chest's turn against the pelvis about the vertical (radians; to first order, the
        spine joints' vertical rotation-vector components summed)."""
        return params.view(params.shape[0], -1, 3)[:, self.spine_slots, 1].sum(1)

    def posed(self, params: torch.Tensor, delta: torch.Tensor | None = None, with_vertices: bool = True):
        """Pose parameters (B, num_params) -> (keypoints (B, 18, 3), vertices (B, Nv, 3) or None,
        the kept joints' transforms (B, len(sub), 4, 4), for `joint_rotation`)."""
        verts, _, kp, _ = self.canonical(delta)
        G = self.joint_transforms(params, delta)
        T_kp = torch.einsum("kj,bjmn->bkmn", self.A_kp, G)
        kp_posed = (T_kp[..., :3, :3] @ kp[None, ..., None])[..., 0] + T_kp[..., :3, 3]
        if not with_vertices:
            return kp_posed, None, G
        T_v = torch.einsum("vj,bjmn->bvmn", self.A_v, G)
        return kp_posed, (T_v[..., :3, :3] @ verts[None, ..., None])[..., 0] + T_v[..., :3, 3], G

    def params_of(self, pose: Pose) -> torch.Tensor:
        """A pose's fitted joints' rotations as pose parameters (num_params,); the other joints' are not representable."""
        return pose.rotvecs[[self.body.joint_index(n) for n in FIT_JOINTS]].reshape(-1).double()

    def to_pose(self, params: np.ndarray | torch.Tensor) -> Pose:
        rot = torch.zeros(self.body.num_joints, 3)
        idx = torch.tensor([self.body.joint_index(n) for n in FIT_JOINTS])
        return Pose(rot.index_copy(0, idx, torch.as_tensor(np.asarray(params), dtype=torch.float32).view(-1, 3)), torch.zeros(3))
