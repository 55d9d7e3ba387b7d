"""Skeleton maps of the body in random plausible poses from random viewpoints (CPPL priors).

ControlBooth generates its prior-preservation images from these with the frozen base model,
so they must be poses and views the class can take: random within the joint limits
(`pfavatar.body.poses`), feet on the ground, cameras from the full azimuth circle.
The folder holds `<id>.png` (the skeleton map) and `<id>.json` (view label, camera, pose,
keypoints), the format `pfavatar.diffusion.skeletons.folder_skeletons` reads.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pfavatar.body.config import BodyConfig
from pfavatar.body.model import Body
from pfavatar.body.poses import PoseSampling, random_pose
from pfavatar.body.sampler import CameraSampler, CameraSamplerConfig
from pfavatar.body.skeleton import skeleton_map
from pfavatar.io.atomic import write_json


def random_pose_skeletons(body: Body, n: int, size: int, seed: int, cfg: BodyConfig = BodyConfig()):
    """Yield n (id, skeleton image (size, size, 3) uint8, metadata dict), deterministic by seed."""
    rng = np.random.default_rng(seed)
    sampler = CameraSampler(body, CameraSamplerConfig(
        width=size, height=size, elevation_deg=cfg.prior_elevation_deg, elevation_start_deg=cfg.prior_elevation_deg,
        radius=cfg.prior_radius, radius_start=cfg.prior_radius, fov_deg=cfg.prior_fov_deg))
    sampling = PoseSampling(scale=cfg.prior_pose_scale)
    for i in range(n):
        pose = random_pose(body, rng, sampling)
        cs = sampler.sample(rng, progress=1.0, part="body")
        img, sk = skeleton_map(body, cs.camera, body.pose(pose))
        meta = {"view": cs.view, "azimuth_deg": cs.azimuth_deg, "elevation_deg": cs.elevation_deg,
                "camera": cs.camera.to_json(), "pose": pose.to_json(body.joint_names), **sk.to_json(size, size)}
        yield f"pose_{i:05d}", img, meta


def write_prior_poses(folder: Path, body: Body, n: int, size: int, seed: int, cfg: BodyConfig = BodyConfig()) -> int:
    import cv2

    from tqdm import tqdm

    folder.mkdir(parents=True, exist_ok=True)
    count = 0
    for pid, img, meta in tqdm(random_pose_skeletons(body, n, size, seed, cfg), total=n, desc="prior poses", leave=False):
        cv2.imwrite(str(folder / f"{pid}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        write_json(folder / f"{pid}.json", meta)
        count += 1
    return count
