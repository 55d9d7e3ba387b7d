"""The SMPL-X backend, through the real `smplx` loader, on a fake model file written at test time.

The fake is a procedural T-posed figure (axis-aligned ellipsoids on SMPL-X's 55-joint tree) in
SMPL-X's file layout and native frame (+Y up, facing +Z, left +X). It has the real vertex count
(10475) because smplx's keypoint vertex ids (nose 9120, eyes, ears, fingertips, toes) are fixed
indices; those vertices are placed where their names say.
"""

import pickle

import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree

from pfavatar.body.config import BodyConfig, build_body
from pfavatar.body.model import PARTS
from pfavatar.body.poses import random_pose
from pfavatar.errors import ConfigError

NUM_VERTS = 10475
PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15]
for _wrist in (20, 21):
    for _f in range(5):  # index, middle, pinky, ring, thumb: 3 joints each
        _base = len(PARENTS)
        PARENTS += [_wrist, _base, _base + 1]
FINGER_Z = {"index": 0.024, "middle": 0.008, "pinky": -0.024, "ring": -0.008}


def _skeleton() -> dict[str, np.ndarray]:
    """Joint heads of a ~1.7 m T-posed figure (left side; the right mirrors x), plus fingertips."""
    from smplx.joint_names import JOINT_NAMES

    j = {
        "pelvis": (0, 0, 0), "left_hip": (0.09, -0.08, 0), "spine1": (0, 0.10, 0), "left_knee": (0.10, -0.48, 0),
        "spine2": (0, 0.22, 0), "left_ankle": (0.10, -0.88, -0.02), "spine3": (0, 0.32, 0),
        "left_foot": (0.11, -0.94, 0.10), "neck": (0, 0.50, 0), "left_collar": (0.07, 0.45, 0),
        "head": (0, 0.58, 0.01), "left_shoulder": (0.18, 0.45, 0), "left_elbow": (0.45, 0.45, 0),
        "left_wrist": (0.70, 0.45, 0), "jaw": (0, 0.61, 0.03), "left_eye_smplhf": (0.032, 0.67, 0.095),
    }
    for f, z in FINGER_Z.items():
        for i, x in enumerate((0.78, 0.815, 0.84, 0.85 if f == "pinky" else 0.86)):
            j[f"left_{f}{i + 1}" if i < 3 else f"left_{f}_tip"] = (x, 0.45, z)
    for i, z in enumerate((0.03, 0.06, 0.085, 0.105)):
        j[f"left_thumb{i + 1}" if i < 3 else "left_thumb_tip"] = (0.72, 0.45, z)
    for name in list(j):
        if name.startswith("left_"):
            x, y, z = j[name]
            j["right_" + name[5:]] = (-x, y, z)
    j = {k: np.array(v, dtype=np.float64) for k, v in j.items()}
    assert all(n in j for n in JOINT_NAMES[:55])
    return j


def _ellipsoid(centre, radii, n_lat: int, n_lon: int):
    """UV ellipsoid, faces counter-clockwise seen from outside."""
    th = np.pi * np.arange(1, n_lat + 1) / (n_lat + 1)
    ph = 2 * np.pi * np.arange(n_lon) / n_lon
    ring = np.stack([np.sin(th)[:, None] * np.cos(ph), np.sin(th)[:, None] * np.sin(ph),
                     np.cos(th)[:, None].repeat(n_lon, 1)], -1).reshape(-1, 3)
    unit = np.concatenate([[[0, 0, 1]], ring, [[0, 0, -1]]])
    r = lambda i, k: 1 + i * n_lon + k % n_lon  # noqa: E731
    faces = [(0, r(0, k), r(0, k + 1)) for k in range(n_lon)]
    for i in range(n_lat - 1):
        for k in range(n_lon):
            faces += [(r(i, k), r(i + 1, k), r(i + 1, k + 1)), (r(i, k), r(i + 1, k + 1), r(i, k + 1))]
    last = len(unit) - 1
    faces += [(last, r(n_lat - 1, k + 1), r(n_lat - 1, k)) for k in range(n_lon)]
    return unit * np.asarray(radii) + np.asarray(centre), np.array(faces)


def _primitives(j):
    """(centre, radii, owner joint, bone start, bone end) per ellipsoid; skinning blends with the
    owner's parent over the first quarter of the bone."""
    prims = [
        ((0, 0, 0), (0.16, 0.11, 0.11), "pelvis", None, None),
        ((0, 0.16, 0), (0.15, 0.09, 0.10), "spine1", j["spine1"], j["spine2"]),
        ((0, 0.27, 0), (0.16, 0.08, 0.11), "spine2", j["spine2"], j["spine3"]),
        ((0, 0.40, 0), (0.17, 0.10, 0.11), "spine3", j["spine3"], j["neck"]),
        ((0, 0.54, 0), (0.05, 0.06, 0.05), "neck", j["neck"], j["head"]),
        ((0, 0.66, 0.01), (0.085, 0.11, 0.10), "head", None, None),
        ((0, 0.60, 0.05), (0.05, 0.03, 0.045), "jaw", j["jaw"], j["jaw"] + (0, 0, 0.06)),
    ]
    for side, s in (("left", 1), ("right", -1)):
        prims += [
            ((s * 0.032, 0.67, 0.095), (0.015,) * 3, f"{side}_eye_smplhf", None, None),
            ((s * 0.12, 0.45, 0), (0.07, 0.045, 0.045), f"{side}_collar", j[f"{side}_collar"], j[f"{side}_shoulder"]),
            ((s * 0.315, 0.45, 0), (0.15, 0.045, 0.045), f"{side}_shoulder", j[f"{side}_shoulder"], j[f"{side}_elbow"]),
            ((s * 0.575, 0.45, 0), (0.14, 0.038, 0.038), f"{side}_elbow", j[f"{side}_elbow"], j[f"{side}_wrist"]),
            ((s * 0.745, 0.45, 0), (0.05, 0.015, 0.042), f"{side}_wrist", j[f"{side}_wrist"], j[f"{side}_middle1"]),
            ((s * 0.095, -0.28, 0), (0.075, 0.22, 0.075), f"{side}_hip", j[f"{side}_hip"], j[f"{side}_knee"]),
            ((s * 0.10, -0.68, 0), (0.055, 0.21, 0.055), f"{side}_knee", j[f"{side}_knee"], j[f"{side}_ankle"]),
            ((s * 0.10, -0.92, 0.03), (0.045, 0.035, 0.09), f"{side}_ankle", j[f"{side}_ankle"], j[f"{side}_foot"]),
            ((s * 0.11, -0.935, 0.14), (0.04, 0.02, 0.045), f"{side}_foot", j[f"{side}_foot"], j[f"{side}_foot"] + (0, 0, 0.09)),
        ]
        for f in ("thumb",) + tuple(FINGER_Z):
            pts = [j[f"{side}_{f}{i}"] for i in (1, 2, 3)] + [j[f"{side}_{f}_tip"]]
            for i in range(3):
                a, b = pts[i], pts[i + 1]
                radii = np.where(np.abs(b - a) > 1e-9, np.abs(b - a) * 0.6, 0.008)
                prims.append(((a + b) / 2, radii, f"{side}_{f}{i + 1}", a, b))
    return prims


def _resolutions(n_prims: int) -> list[tuple[int, int]]:
    """(n_lat, n_lon) per primitive so the vertex count is exactly SMPL-X's: the first two
    (pelvis and spine1) absorb the remainder."""
    base = (10, 16)
    rest = NUM_VERTS - (n_prims - 2) * (base[0] * base[1] + 2) - 4
    for a in range(10, 40):
        for b in range(12, 40):
            left = rest - a * b
            for c in range(10, 40):
                if left > 0 and left % c == 0 and 12 <= left // c <= 60:
                    return [(a, b), (c, left // c)] + [base] * (n_prims - 2)
    raise AssertionError("no resolution split")


def fake_smplx_data(seed: int = 0) -> dict[str, np.ndarray]:
    """The arrays of an SMPL-X model file (npz/pkl layout read by smplx.SMPLX)."""
    from smplx.joint_names import JOINT_NAMES
    from smplx.vertex_ids import vertex_ids

    rng = np.random.default_rng(seed)
    names = list(JOINT_NAMES[:55])
    j = _skeleton()
    prims = _primitives(j)
    verts, faces, weights, owner_of = [], [], [], []
    for (centre, radii, owner, a, b), (n_lat, n_lon) in zip(prims, _resolutions(len(prims))):
        v, f = _ellipsoid(centre, radii, n_lat, n_lon)
        w = np.zeros((len(v), 55))
        o = names.index(owner)
        if a is None:
            w[:, o] = 1.0
        else:
            d = np.asarray(b) - np.asarray(a)
            s = (v - a) @ d / (d @ d)
            wp = np.clip(0.5 - 2 * s, 0.0, 0.5)
            w[:, o], w[:, PARENTS[o]] = 1 - wp, wp
        faces.append(f + sum(len(x) for x in verts))
        verts.append(v)
        weights.append(w)
        owner_of.append(np.full(len(v), len(owner_of)))
    verts, faces, weights, owner_of = map(np.concatenate, (verts, faces, weights, owner_of))
    assert len(verts) == NUM_VERTS

    # Place smplx's named keypoint vertices: the extreme vertex of a primitive in a direction.
    prim_index = {p[2]: i for i, p in enumerate(prims)}
    targets = {"nose": ("head", (0, -0.2, 1)), "leye": ("left_eye_smplhf", (0, 0, 1)),
               "reye": ("right_eye_smplhf", (0, 0, 1)), "lear": ("head", (1, 0, 0)), "rear": ("head", (-1, 0, 0))}
    for side, s in (("l", 1), ("r", -1)):
        full = "left" if side == "l" else "right"
        targets[side + "thumb"] = (f"{full}_thumb3", (0, 0, 1))
        for f in FINGER_Z:
            targets[side + f] = (f"{full}_{f}3", (s, 0, 0))
        S = side.upper()
        targets[S + "BigToe"] = (f"{full}_foot", (-0.4 * s, 0, 1))
        targets[S + "SmallToe"] = (f"{full}_foot", (0.4 * s, -0.3, 1))
        targets[S + "Heel"] = (f"{full}_ankle", (0, -0.3, -1))
    order = np.arange(NUM_VERTS)
    position = np.arange(NUM_VERTS)  # position[old] = new index
    for name, (prim, direction) in targets.items():
        cand = np.flatnonzero(owner_of == prim_index[prim])
        src = cand[np.argmax(verts[cand] @ np.asarray(direction, dtype=np.float64))]
        dst, p = vertex_ids["smplx"][name], position[src]
        order[dst], order[p] = order[p], order[dst]
        position[order[dst]], position[order[p]] = dst, p
    verts, weights = verts[order], weights[order]
    faces = position[faces]

    # A joint regressor that reproduces the skeleton: affine weights on the nearest vertices.
    tree = cKDTree(verts)
    J_regressor = np.zeros((55, NUM_VERTS))
    for i, n in enumerate(names):
        _, near = tree.query(j[n], k=24)
        A = np.vstack([verts[near].T, np.ones(len(near))])
        J_regressor[i, near] = np.linalg.lstsq(A, np.append(j[n], 1.0), rcond=None)[0]
    assert np.allclose(J_regressor @ verts, np.stack([j[n] for n in names]), atol=1e-6)
    shapedirs = np.zeros((NUM_VERTS, 3, 20))  # 10 shape + 10 expression directions
    shapedirs[:, :, 0] = 0.04 * verts  # beta0: overall size
    for k in range(1, 20):
        shapedirs[:, :, k] = verts @ (0.01 * rng.standard_normal((3, 3))).T
    kintree = np.array([PARENTS, list(range(55))], dtype=np.int64).astype(np.uint32)
    kintree[0, 0] = np.iinfo(np.uint32).max
    return {
        "v_template": verts.astype(np.float32), "f": faces.astype(np.uint32),
        "shapedirs": shapedirs.astype(np.float32), "posedirs": np.zeros((NUM_VERTS, 3, 54 * 9), np.float32),
        "J_regressor": J_regressor.astype(np.float32), "weights": weights.astype(np.float32),
        "kintree_table": kintree,
        "hands_componentsl": np.eye(45, dtype=np.float32), "hands_componentsr": np.eye(45, dtype=np.float32),
        "hands_meanl": (0.1 * rng.standard_normal(45)).astype(np.float32),
        "hands_meanr": (0.1 * rng.standard_normal(45)).astype(np.float32),
        "lmk_faces_idx": rng.integers(0, len(faces), 51).astype(np.int64),
        "lmk_bary_coords": np.full((51, 3), 1 / 3, np.float32),
    }


@pytest.fixture(scope="module")
def fake(tmp_path_factory):
    data = fake_smplx_data()
    folder = tmp_path_factory.mktemp("smplx_models")
    np.savez_compressed(folder / "SMPLX_NEUTRAL.npz", **data)
    return folder, data


@pytest.fixture(scope="module")
def sbody(fake):
    return build_body(BodyConfig(model="smplx", smplx_path=str(fake[0])))


def test_canonical_body_keeps_outward_winding(sbody):
    """The backend's canonical (A-posed) mesh keeps SMPL-X's counter-clockwise-from-outside faces:
    renderers and the mesh prior's inside test rely on it."""
    v, f = sbody.vertices.numpy().astype(np.float64), sbody.faces.numpy().astype(np.int64)
    volume = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6
    assert volume > 0.02


def test_loads_through_the_real_smplx_loader(fake, sbody, monkeypatch):
    import smplx

    from pfavatar.body import smplx_model

    folder, d = fake
    calls = []
    real = smplx.SMPLX
    monkeypatch.setattr(smplx, "SMPLX", lambda *a, **k: calls.append(a) or real(*a, **k))
    smplx_model._load_smplx.cache_clear()
    m = smplx_model.SMPLXModel(folder)
    assert calls and calls[0][0].endswith("SMPLX_NEUTRAL.npz")
    assert np.allclose(m.data.v_template, d["v_template"]) and np.array_equal(m.data.faces, d["f"])
    assert m.data.parents == PARENTS and np.allclose(m.data.weights, d["weights"])
    assert m.shape_names() == [f"beta{i}" for i in range(10)]
    assert sbody.name == "smplx" and sbody.num_joints == 55 and len(sbody.vertices) == NUM_VERTS
    assert sbody.has_fingers and sbody.joint_index("l_wrist") == 20
    assert sbody.skin_indices.shape[1] >= 2  # blended influences survive the sparse conversion


def test_world_convention_and_a_pose(sbody):
    v = sbody.vertices
    assert abs(float(v[:, 1].min())) < 1e-5  # feet on y = 0
    assert 1.5 < float(v[:, 1].max()) < 1.9  # standing, +Y up
    kp, hands = sbody.keypoints()
    assert kp[0, 1] > kp[1, 1] > kp[8, 1]  # nose above neck above hips
    assert kp[0, 2] > kp[16:18, 2].mean()  # nose in front of the ears: faces +Z
    for left, right in ((5, 2), (11, 8), (15, 14), (17, 16)):  # shoulders, hips, eyes, ears: the left on +X
        assert kp[left, 0] > 0 > kp[right, 0]
    for s, e in ((5, 6), (6, 7), (2, 3)):  # arms ~45 degrees below horizontal, elbows straight
        d = (kp[e] - kp[s]).numpy()
        assert 40 < np.degrees(np.arctan2(-d[1], abs(d[0]))) < 50
    for s, e in ((11, 12), (8, 9)):  # legs slightly apart (5 degrees)
        d = (kp[e] - kp[s]).numpy()
        assert 2 < np.degrees(np.arctan2(abs(d[0]), -d[1])) < 8
    assert hands.shape == (2, 21, 3) and hands[0, :, 0].min() > 0.3 > -0.3 > hands[1, :, 0].max()


def test_lbs_round_trip(sbody):
    pose = random_pose(sbody, np.random.default_rng(0))
    pts = sbody.vertices[::5] + 0.005 * torch.randn(len(sbody.vertices[::5]), 3, generator=torch.Generator().manual_seed(0))
    skin = sbody.skinning_at(pts)
    posed = sbody.lbs(pts, pose, skin)
    assert (posed - pts).norm(dim=-1).max() > 0.05  # the pose actually moves points
    assert (sbody.inverse_lbs(posed, pose, skin) - pts).abs().max() < 1e-4
    assert float((sbody.inverse_lbs(posed, pose) - pts).norm(dim=-1).median()) < 1e-4


def test_keypoints_lie_on_or_in_the_mesh(sbody):
    for posed in (None, sbody.pose(random_pose(sbody, np.random.default_rng(1)))):
        verts = sbody.vertices if posed is None else posed.vertices
        kp, hands = sbody.keypoints(posed)
        assert kp.shape == (18, 3) and hands.shape == (2, 21, 3)
        dist, _ = cKDTree(verts.numpy()).query(torch.cat([kp, hands.reshape(-1, 3)]).numpy())
        body_d, hand_d = dist[:18], dist[18:].reshape(2, 21)
        assert body_d[[0, 14, 15, 16, 17]].max() < 1e-5 and hand_d[:, 4::4].max() < 1e-5  # face/tip vertices
        assert dist.max() < 0.12  # joints sit inside their limbs
    _, hands = sbody.keypoints()
    reach = (hands - hands[:, :1]).norm(dim=-1)  # from the wrist: each finger's keypoints run outwards
    for f in range(5):
        assert (reach[:, 4 * f + 2: 4 * f + 5] > reach[:, 4 * f + 1: 4 * f + 4]).all(), f


def test_part_labels_from_skinning_weights(sbody):
    for part in PARTS:
        assert (sbody.part_labels == PARTS.index(part)).sum() > 50, part
    kp, _ = sbody.keypoints()
    head = sbody.vertices[sbody.region_mask("head")]
    assert float(head[:, 1].min()) > float(kp[2:6:3, 1].max())  # the head is above the shoulders
    lh, faces = sbody.part_mesh("left_hand")
    assert len(faces) > 100 and float(lh[:, 0].min()) > 0.3
    rf = sbody.vertices[sbody.region_mask("right_foot")]
    assert float(rf[:, 0].max()) < 0 and float(rf[:, 1].max()) < 0.2
    assert sbody.region_mask("face").sum() > 20


def test_betas_shape_the_body(fake, sbody):
    big = build_body(BodyConfig(model="smplx", smplx_path=str(fake[0]), shape={"beta0": 2.0}))
    assert big.shape["beta0"] == 2.0 and big.shape["beta1"] == 0.0
    assert float(big.vertices[:, 1].max()) > float(sbody.vertices[:, 1].max()) * 1.05
    with pytest.raises(ConfigError, match="unknown SMPL-X shape parameter 'gender'"):
        build_body(BodyConfig(model="smplx", smplx_path=str(fake[0]), shape={"gender": 1.0}))


def test_pkl_file_and_gender_lookup(fake, sbody, tmp_path):
    (tmp_path / "smplx").mkdir()
    with open(tmp_path / "smplx" / "SMPLX_FEMALE.pkl", "wb") as fh:
        pickle.dump(fake[1], fh)
    female = build_body(BodyConfig(model="smplx", smplx_path=str(tmp_path), smplx_gender="female"))
    assert torch.allclose(female.vertices, sbody.vertices, atol=1e-5)
    with pytest.raises(ConfigError, match=r"body\.smplx_path.*SMPLX_MALE\.npz"):
        build_body(BodyConfig(model="smplx", smplx_path=str(tmp_path), smplx_gender="male"))


def test_a_file_not_in_the_native_frame_is_refused(fake, tmp_path):
    turned = dict(fake[1])  # rotated 180 degrees about +Y: faces -Z, its left on -X
    turned["v_template"] = turned["v_template"] * np.array([-1, 1, -1], np.float32)
    np.savez_compressed(tmp_path / "turned.npz", **turned)
    with pytest.raises(ConfigError, match=r"body\.smplx_path.*native frame"):
        build_body(BodyConfig(model="smplx", smplx_path=str(tmp_path / "turned.npz")))


def test_missing_or_bad_files_name_the_key(tmp_path):
    for path in ("", "no/such/smplx_folder", str(tmp_path)):
        with pytest.raises(ConfigError, match=r"body\.smplx_path"):
            build_body(BodyConfig(model="smplx", smplx_path=path))
    np.savez(tmp_path / "broken.npz", v_template=np.zeros((3, 3)))
    with pytest.raises(ConfigError, match=r"body\.smplx_path.*broken\.npz could not be loaded"):
        build_body(BodyConfig(model="smplx", smplx_path=str(tmp_path / "broken.npz")))


def test_config_section():
    from pfavatar.config import from_dict
    from pfavatar.workflow_config import load_yaml
    from pfavatar.body.cache import REPO_ROOT

    cfg = from_dict(BodyConfig, load_yaml(REPO_ROOT / "config/config.yaml")["body"], "body")
    assert cfg == BodyConfig()  # the YAML lists every option with its default
    with pytest.raises(ConfigError, match="smplx_gender"):
        from_dict(BodyConfig, {"model": "smplx", "smplx_gender": "child"}, "body")
