"""The rigged GLB: Khronos-valid, and its skin, played by glTF's rules, moves the mesh as the body moves."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pygltflib as gl
import pytest
import torch

from pfavatar.avatar.rigged import rigged_glb, transfer_weights
from pfavatar.body.posed_space import PosedSpace
from pfavatar.body.poses import walk_pose

ROOT = Path(__file__).resolve().parents[2]
VALIDATOR = ROOT / ".venv" / "node" / "node_modules" / "gltf-validator"


@pytest.fixture(scope="module")
def glb(body):
    """The body mesh itself (pushed 1 cm out) as the avatar, with three walk frames."""
    normals = torch.nn.functional.normalize(body.vertices - body.vertices.mean(0), dim=1)
    verts = (body.vertices + 0.01 * normals).numpy()
    colors = np.full((len(verts), 4), 200, np.uint8)
    motion = [walk_pose(body, p) for p in (0.0, 0.25, 0.5)]
    return verts, motion, rigged_glb(verts, body.faces.numpy(), colors, body, motion, 10.0)


def test_weights_are_top4_and_normalised(body):
    joints, weights = transfer_weights(body, body.vertices.numpy()[:500])
    assert joints.shape == (500, 4) and (weights >= 0).all()
    assert np.abs(weights.sum(1) - 1).max() < 2e-7 * 4


@pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed")
def test_khronos_validator_reports_no_errors(glb, tmp_path):
    assert VALIDATOR.is_dir(), "make setup installs the glTF validator into .venv/node"
    path = tmp_path / "a.glb"
    path.write_bytes(glb[2])
    env = dict(os.environ, NODE_PATH=str(VALIDATOR.parent))
    run = subprocess.run(["node", str(ROOT / "tests" / "avatar" / "validate_gltf.cjs"), str(path)], capture_output=True, text=True, env=env)
    report = json.loads(run.stdout)
    assert report["numErrors"] == 0, report["messages"]
    assert report["hasSkins"] and report["animationCount"] == 1


def _trs(node, rotation=None, translation=None):
    t = np.array(translation if translation is not None else (node.translation or [0, 0, 0]), np.float64)
    x, y, z, w = rotation if rotation is not None else (node.rotation or [0, 0, 0, 1])
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = R, t
    return M


def test_gltf_skinning_matches_the_body_pose(body, glb):
    """Skin the GLB at animation frame 1 by the glTF rules; compare with the body's own skinning."""
    verts, motion, data = glb
    g = gl.GLTF2.load_from_bytes(data)
    blob = g.binary_blob()

    def read(i):
        a, v = g.accessors[i], g.bufferViews[g.accessors[i].bufferView]
        dtype = {gl.FLOAT: np.float32, gl.UNSIGNED_BYTE: np.uint8, gl.UNSIGNED_SHORT: np.uint16}[a.componentType]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[a.type]
        return np.frombuffer(blob, dtype, a.count * width, v.byteOffset).reshape(a.count, width)

    anim, frame = g.animations[0], 1
    local = {}
    for ch in anim.channels:
        local.setdefault(ch.target.node, {})[ch.target.path] = read(anim.samplers[ch.sampler].output)[frame]
    skin = g.skins[0]
    world = {}

    def walk(n, parent):
        node = g.nodes[n]
        world[n] = parent @ _trs(node, local.get(n, {}).get("rotation"), local.get(n, {}).get("translation"))
        for c in node.children or []:
            walk(c, world[n])

    walk(skin.skeleton, np.eye(4))
    ibm = read(skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    prim = g.meshes[0].primitives[0]
    pos, joints, weights = read(prim.attributes.POSITION), read(prim.attributes.JOINTS_0), read(prim.attributes.WEIGHTS_0)
    mats = np.stack([world[j] @ ibm[k] for k, j in enumerate(skin.joints)])
    skinned = np.einsum("nk,nkij->nij", weights, mats[joints.astype(int)])
    out = np.einsum("nij,nj->ni", skinned[:, :3, :3], pos) + skinned[:, :3, 3]
    truth = PosedSpace.of(body, motion[frame], 0.1).skin(verts.astype(np.float64))
    err = np.linalg.norm(out - truth, axis=1)
    assert np.linalg.norm(truth - verts, axis=1).max() > 0.1  # the frame really moves the body
    assert np.median(err) < 0.005 and np.quantile(err, 0.99) < 0.03, (np.median(err), np.quantile(err, 0.99))
