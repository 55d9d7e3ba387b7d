"""Motions: pose sequences for a body, from the formats a user has.

A `Motion` is a list of `Pose`s (rotations relative to the canonical pose in world axes, see
`pfavatar.body.kinematics`) at a frame rate. Where they come from:
- `pfavatar.body.walk`: the walk cycle that ships with Anny, retargeted with two-bone IK;
- `pfavatar.body.motion_formats`: BVH, SMPL-X / AMASS `.npz` and the project's own JSON files,
  and `load_motion` (a name or a file -> a Motion);
- `pfavatar.body.retarget`: source rotations onto a body's skeleton, joints matched by name.
"""

from __future__ import annotations

from dataclasses import dataclass

from pfavatar.body.model import Pose
from pfavatar.errors import InputError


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
