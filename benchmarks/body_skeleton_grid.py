"""Write results/inspect/skeleton_grid.png: skeleton maps of the canonical body from the camera
sampler (front, side, back, face zoom, hand zoom), each above a grey render of the same view."""

from pathlib import Path

import cv2
import numpy as np

from pfavatar.body.anny_model import AnnyModel
from pfavatar.body.camera import Camera
from pfavatar.body.raster import render_mesh
from pfavatar.body.sampler import CameraSampler, CameraSamplerConfig
from pfavatar.body.skeleton import skeleton_map

SIZE = 384


def main():
    body = AnnyModel().build()
    sampler = CameraSampler(body, CameraSamplerConfig(width=SIZE, height=SIZE))
    rng = np.random.default_rng(0)
    tiles = []
    for label, part, az, el in (("front", "body", 0, 10), ("side", "body", 90, 10), ("back", "body", 180, 10),
                                ("face zoom", "face", 25, 5), ("hand zoom", "left_hand", 30, 10)):
        s = sampler.sample(rng, part=part)  # the sampler's radius, FOV and part-centred target ...
        cam = Camera.orbit(az, el, s.radius, s.fov_deg, SIZE, SIZE, target=s.target)  # ... at a fixed angle
        skel, _ = skeleton_map(body, cam)
        grey = (render_mesh(cam, body.vertices, body.faces).rgb * 255).astype(np.uint8)
        tile = np.concatenate([skel, grey], 0)
        cv2.putText(tile, f"{label} ({s.part})", (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1)
        tiles.append(tile)
    out = Path(__file__).resolve().parents[1] / "results" / "inspect" / "skeleton_grid.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), cv2.cvtColor(np.concatenate(tiles, 1), cv2.COLOR_RGB2BGR))
    print(out)


if __name__ == "__main__":
    main()
