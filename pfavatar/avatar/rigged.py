"""The avatar mesh as a rigged, animated glTF: avatar/<subject>/avatar_rigged.glb.

The body model's skeleton becomes a glTF skin: one node per joint at its canonical head
(identity rest rotations, so the canonical A-pose is the bind pose and each inverse bind
matrix is a translation by -head), the mesh's JOINTS_0/WEIGHTS_0 are the body model's
skinning weights carried to each avatar vertex from the nearest point of the canonical body
surface (its triangle's three vertices blended barycentrically), cut to the 4 largest and
renormalised. Pose rotations of `pfavatar.body.kinematics` are, for this node layout, exactly
the joints' local glTF rotations (G_child = G_parent R_about(head)), so a motion becomes the
animation without conversion: per joint a rotation channel, plus the root's translation.
The world convention (metres, +Y up, facing +Z) is glTF's own. The surface is the baked UV
texture (`pfavatar.nerf.bake`) on an unlit material (KHR_materials_unlit): the NeRF's colour is
already the lit appearance. pygltflib writes the JSON structure; buffers are packed here (4-byte
aligned, POSITION with min/max). The same file with the `VRMC_vrm` extension is `avatar.vrm`.
"""

from __future__ import annotations

import numpy as np
import pygltflib as gl
import torch

from pfavatar.body.model import Body, Pose
from pfavatar.body.posed_space import SurfaceQuery
from pfavatar.io.images import png_bytes
from pfavatar.nerf.bake import TexturedMesh

MAX_INFLUENCES = 4


def transfer_weights(body: Body, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Top-4 skinning (joints (N, 4) int, weights (N, 4) float32 summing to 1) of canonical points."""
    face, bary, _ = SurfaceQuery(body.vertices.numpy(), body.faces.numpy()).query(vertices)
    tri = body.faces.numpy()[face]  # (N, 3)
    idx = body.skin_indices.numpy()[tri]  # (N, 3, K)
    w = body.skin_weights.numpy()[tri] * bary[:, :, None]
    dense = np.zeros((len(vertices), body.num_joints))
    rows = np.broadcast_to(np.arange(len(vertices))[:, None, None], idx.shape)
    np.add.at(dense, (rows.reshape(-1), idx.reshape(-1)), w.reshape(-1))
    joints = np.argsort(-dense, axis=1)[:, :MAX_INFLUENCES]
    weights = np.take_along_axis(dense, joints, 1)
    weights = weights / weights.sum(1, keepdims=True)
    weights = weights.astype(np.float32)
    joints = np.where(weights > 0, joints, 0)
    top = weights.argmax(1)  # absorb float32 rounding so each row sums to 1 within the spec's tolerance
    weights[np.arange(len(weights)), top] += 1.0 - weights.sum(1)
    return joints, weights


def _quaternions(rotvecs: np.ndarray) -> np.ndarray:
    """Axis-angle (..., 3) -> unit quaternions (..., 4) in glTF's XYZW order."""
    angle = np.linalg.norm(rotvecs, axis=-1, keepdims=True)
    axis = np.where(angle > 1e-12, rotvecs / np.maximum(angle, 1e-12), 0.0)
    return np.concatenate([axis * np.sin(angle / 2), np.cos(angle / 2)], -1)


class _Packer:
    """Appends typed arrays to one binary buffer as bufferViews + accessors."""

    TYPES = {1: gl.SCALAR, 2: gl.VEC2, 3: gl.VEC3, 4: gl.VEC4, 16: gl.MAT4}
    COMPONENTS = {np.float32: gl.FLOAT, np.uint8: gl.UNSIGNED_BYTE, np.uint16: gl.UNSIGNED_SHORT, np.uint32: gl.UNSIGNED_INT}

    def __init__(self, gltf: gl.GLTF2):
        self.gltf, self.blob = gltf, bytearray()

    def view(self, data: bytes, target: int | None = None) -> int:
        """A 4-byte aligned bufferView of `data`; returns its index."""
        while len(self.blob) % 4:
            self.blob.append(0)
        self.gltf.bufferViews.append(gl.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(data), target=target))
        self.blob += data
        return len(self.gltf.bufferViews) - 1

    def add(self, array: np.ndarray, target: int | None = None, normalized: bool = False, bounds: bool = False) -> int:
        array = np.ascontiguousarray(array)
        width = 1 if array.ndim == 1 else int(np.prod(array.shape[1:]))
        view = self.view(array.tobytes(), target)
        flat = array.reshape(len(array), width)
        acc = gl.Accessor(bufferView=view, componentType=self.COMPONENTS[array.dtype.type],
                          count=len(array), type=self.TYPES[width], normalized=normalized or None)
        if bounds:
            acc.min, acc.max = flat.min(0).tolist(), flat.max(0).tolist()
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1


def rigged_glb(mesh: TexturedMesh, body: Body, motion: list[Pose] | None = None, fps: float = 24.0,
               name: str = "avatar", extensions: dict | None = None) -> bytes:
    """Binary glTF of the textured canonical avatar mesh skinned to `body`'s skeleton, with `motion`
    as its animation; `extensions` (name -> object) are added at the top level and declared used."""
    vertices = np.asarray(mesh.vertices, np.float32)
    joints, weights = transfer_weights(body, vertices)
    J = body.num_joints
    heads = body.joints.numpy().astype(np.float32)
    gltf = gl.GLTF2(asset=gl.Asset(version="2.0", generator="pfavatar"), scene=0)
    pack = _Packer(gltf)
    attrs = gl.Attributes(
        POSITION=pack.add(vertices, gl.ARRAY_BUFFER, bounds=True),
        NORMAL=pack.add(np.asarray(mesh.normals, np.float32), gl.ARRAY_BUFFER),
        TEXCOORD_0=pack.add(np.asarray(mesh.uv, np.float32), gl.ARRAY_BUFFER),
        JOINTS_0=pack.add(joints.astype(np.uint8 if J <= 256 else np.uint16), gl.ARRAY_BUFFER),
        WEIGHTS_0=pack.add(weights, gl.ARRAY_BUFFER),
    )
    indices = pack.add(np.asarray(mesh.faces, np.uint32).reshape(-1), gl.ELEMENT_ARRAY_BUFFER)
    gltf.images.append(gl.Image(bufferView=pack.view(png_bytes(mesh.texture)), mimeType="image/png", name="texture"))
    gltf.samplers.append(gl.Sampler(magFilter=gl.LINEAR, minFilter=gl.LINEAR_MIPMAP_LINEAR))
    gltf.textures.append(gl.Texture(source=0, sampler=0))
    gltf.materials.append(gl.Material(name="baked", extensions={"KHR_materials_unlit": {}}, pbrMetallicRoughness=gl.PbrMetallicRoughness(
        baseColorTexture=gl.TextureInfo(index=0), metallicFactor=0.0, roughnessFactor=1.0)))
    gltf.extensionsUsed = ["KHR_materials_unlit", *(extensions or {})]
    gltf.meshes.append(gl.Mesh(name=name, primitives=[gl.Primitive(attributes=attrs, indices=indices, material=0)]))
    # joint nodes 0..J-1 (rest: translation from the parent's head, no rotation), then the mesh node
    for j in range(J):
        p = body.parents[j]
        t = heads[j] - (heads[p] if p >= 0 else 0.0)
        kids = [k for k in range(J) if body.parents[k] == j]
        gltf.nodes.append(gl.Node(name=body.joint_names[j], translation=t.tolist(), children=kids or None))
    ibm = np.tile(np.eye(4, dtype=np.float32), (J, 1, 1))
    ibm[:, :3, 3] = -heads
    gltf.skins.append(gl.Skin(name="body", joints=list(range(J)), skeleton=0,
                              inverseBindMatrices=pack.add(ibm.transpose(0, 2, 1).reshape(J, 16))))  # column-major
    gltf.nodes.append(gl.Node(name=name, mesh=0, skin=0))
    gltf.scenes.append(gl.Scene(nodes=[J, 0]))
    if motion:
        _add_animation(gltf, pack, body, motion, fps, heads)
    if extensions:
        gltf.extensions = dict(extensions)
    gltf.buffers.append(gl.Buffer(byteLength=len(pack.blob)))
    gltf.set_binary_blob(bytes(pack.blob))
    return b"".join(gltf.save_to_bytes())


def _add_animation(gltf: gl.GLTF2, pack: _Packer, body: Body, motion: list[Pose], fps: float, heads: np.ndarray) -> None:
    rot = torch.stack([p.rotvecs for p in motion]).double().numpy()  # (T, J, 3)
    trans = torch.stack([p.translation for p in motion]).numpy().astype(np.float32)
    times = pack.add((np.arange(len(motion)) / fps).astype(np.float32), bounds=True)
    anim = gl.Animation(name="walk", samplers=[], channels=[])
    moving = [j for j in range(body.num_joints) if np.abs(rot[:, j]).max() > 1e-6]
    for j in moving:
        anim.samplers.append(gl.AnimationSampler(input=times, output=pack.add(_quaternions(rot[:, j]).astype(np.float32)),
                                                 interpolation=gl.ANIM_LINEAR))
        anim.channels.append(gl.AnimationChannel(sampler=len(anim.samplers) - 1, target=gl.AnimationChannelTarget(node=j, path="rotation")))
    anim.samplers.append(gl.AnimationSampler(input=times, output=pack.add(heads[0] + trans), interpolation=gl.ANIM_LINEAR))
    anim.channels.append(gl.AnimationChannel(sampler=len(anim.samplers) - 1, target=gl.AnimationChannelTarget(node=0, path="translation")))
    gltf.animations.append(anim)
