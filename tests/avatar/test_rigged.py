"""The rigged GLB and the VRM: Khronos-valid, the VRM's humanoid map names the body's joints, and
the skin, played by glTF's rules, moves the mesh as the body moves."""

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
from pfavatar.avatar.vrm import VRM_LICENSE, vrm_extension
from pfavatar.nerf.bake import TexturedMesh
from pfavatar.body.posed_space import PosedSpace
from pfavatar.body.poses import walk_pose

ROOT = Path(__file__).resolve().parents[2]
VALIDATOR = ROOT / ".venv" / "node" / "node_modules" / "gltf-validator"


REQUIRED_BONES = {"hips", "spine", "head", "leftUpperArm", "leftLowerArm", "leftHand", "rightUpperArm", "rightLowerArm",
                  "rightHand", "leftUpperLeg", "leftLowerLeg", "leftFoot", "rightUpperLeg", "rightLowerLeg", "rightFoot"}


def _mesh(body) -> TexturedMesh:
    """The body mesh itself (pushed 1 cm out) as the avatar, with a planar UV map onto a small texture."""
    normals = torch.nn.functional.normalize(body.vertices - body.vertices.mean(0), dim=1)
    verts = (body.vertices + 0.01 * normals).numpy()
    lo, hi = verts.min(0), verts.max(0)
    uv = ((verts[:, :2] - lo[:2]) / (hi[:2] - lo[:2])).astype(np.float32)
    texture = np.random.default_rng(0).uniform(0, 1, (16, 16, 3)).astype(np.float32)
    return TexturedMesh(verts, body.faces.numpy().astype(np.uint32), uv, normals.numpy(), texture)


@pytest.fixture(scope="module")
def glb(body):
    """(vertices, motion, GLB bytes, VRM bytes) with three walk frames."""
    mesh = _mesh(body)
    motion = [walk_pose(body, p) for p in (0.0, 0.25, 0.5)]
    vrm = rigged_glb(mesh, body, motion, 10.0, "test", {"VRMC_vrm": vrm_extension(body, "test")})
    return mesh.vertices, motion, rigged_glb(mesh, body, motion, 10.0), vrm


def _validate(data: bytes, tmp_path: Path) -> dict:
    assert VALIDATOR.is_dir(), "make setup installs the glTF validator into .venv/node"
    path = tmp_path / "a.glb"
    path.write_bytes(data)
    env = dict(os.environ, NODE_PATH=str(VALIDATOR.parent))
    run = subprocess.run(["node", str(ROOT / "tests" / "avatar" / "validate_gltf.cjs"), str(path)], capture_output=True, text=True, env=env)
    return json.loads(run.stdout)


def test_weights_are_top4_and_normalised(body):
    joints, weights = transfer_weights(body, body.vertices.numpy()[:500])
    assert joints.shape == (500, 4) and (weights >= 0).all()
    assert np.abs(weights.sum(1) - 1).max() < 2e-7 * 4


@pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed")
def test_khronos_validator_reports_no_errors_nor_warnings(glb, tmp_path):
    report = _validate(glb[2], tmp_path)
    assert report["numErrors"] == 0 and report["numWarnings"] == 0, report["messages"]
    assert report["hasSkins"] and report["animationCount"] == 1
    vrm = _validate(glb[3], tmp_path)  # the validator does not know VRMC_vrm: it may say so, nothing else
    assert vrm["numErrors"] == 0, vrm["messages"]


def test_vrm_humanoid_maps_the_body_skeleton(body, glb):
    g = gl.GLTF2.load_from_bytes(glb[3])
    assert "VRMC_vrm" in g.extensionsUsed
    ext = g.extensions["VRMC_vrm"]
    assert ext["specVersion"] == "1.0" and ext["meta"]["licenseUrl"] == VRM_LICENSE
    assert "Apache License 2.0" in ext["meta"]["thirdPartyLicenses"] and ext["meta"]["name"] == "test" and ext["meta"]["authors"]
    bones = {b: v["node"] for b, v in ext["humanoid"]["humanBones"].items()}
    assert REQUIRED_BONES | {"chest", "neck", "leftShoulder"} <= set(bones)
    names = {b: g.nodes[n].name for b, n in bones.items()}
    assert names["hips"] == "root" and names["leftUpperArm"] == "upperarm01.L" and names["rightFoot"] == "foot.R"
    # the character's left is +X (the body faces +Z)
    assert body.joints[bones["leftHand"], 0] > 0.3 > -0.3 > body.joints[bones["rightHand"], 0]
    assert len(set(bones.values())) == len(bones)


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
    verts, motion, data, _ = glb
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
