"""Body-model and renderer figures: Anny build time (first = empty cache, cached), posing, a
512 x 512 render (plain, textured, 2x supersampled) and a skeleton map, at 1 and 2 threads.

    python benchmarks/body_render.py [--cold]   # --cold builds into a fresh temporary cache
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import torch


def timeit(fn, repeat=5):
    fn()
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cold", action="store_true", help="also time a build into an empty cache (~1 min)")
    args = ap.parse_args()
    build = "import time; t=time.time(); from pfavatar.body.anny_model import AnnyModel; AnnyModel().build(); print(time.time()-t)"
    if args.cold:
        with tempfile.TemporaryDirectory() as d:
            env = dict(os.environ, PFAVATAR_CACHE=d)
            out = subprocess.run([sys.executable, "-c", build], env=env, capture_output=True, text=True, check=True)
            print(f"body build, empty cache (incl. imports): {float(out.stdout.split()[-1]):.1f} s")
    out = subprocess.run([sys.executable, "-c", build], capture_output=True, text=True, check=True)
    print(f"body build, cached (incl. imports):      {float(out.stdout.split()[-1]):.2f} s")

    from pfavatar.body.anny_model import AnnyModel
    from pfavatar.body.camera import Camera
    from pfavatar.body.poses import random_pose
    from pfavatar.body.raster import render_mesh
    from pfavatar.body.skeleton import skeleton_map
    from pfavatar.synth.appearance import bake_texture, sample_look

    body = AnnyModel().build()
    tex = torch.from_numpy(bake_texture(body, sample_look(np.random.default_rng(0)), 1024))
    cam = Camera.orbit(30, 10, 3.0, 40, 512, 512, target=(0, 0.9, 0))
    pose = random_pose(body, np.random.default_rng(0))
    print(f"mesh: {len(body.vertices)} vertices, {len(body.faces)} triangles; load average {os.getloadavg()[0]:.1f}")
    for threads in (1, 2):
        torch.set_num_threads(threads)
        rows = {
            "pose (LBS)": lambda: body.pose(pose),
            "render 512 grey": lambda: render_mesh(cam, body.vertices, body.faces),
            "render 512 textured": lambda: render_mesh(cam, body.vertices, body.faces, uv=body.uv, uv_faces=body.uv_faces, texture=tex),
            "render 512 textured 2x SSAA": lambda: render_mesh(cam, body.vertices, body.faces, uv=body.uv, uv_faces=body.uv_faces, texture=tex, supersample=2),
            "skeleton map 512 (culled)": lambda: skeleton_map(body, cam),
        }
        for name, fn in rows.items():
            print(f"threads={threads}  {name:30s} {timeit(fn) * 1000:8.1f} ms")


if __name__ == "__main__":
    main()
