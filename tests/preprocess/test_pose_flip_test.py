"""The pose stage's flip test: the detector also sees the mirrored photo, and the two detections,
mapped back and matched side to side, are averaged."""

import numpy as np
import pytest

from pfavatar.preprocess import pose as pose_mod
from pfavatar.preprocess.pose import BLAZEPOSE_MIRROR, PoseConfig, detect_body, match_flipped, unmirror
from pfavatar.preprocess.segment import Rejected

W = 300


def _landmarks(seed: int) -> np.ndarray:
    """A person-sized (33, 4) landmark set whose left side sits right of its right side."""
    rng = np.random.default_rng(seed)
    lms = np.zeros((33, 4))
    lms[:, 0] = 150 + rng.uniform(-60, 60, 33)
    lms[:, 1] = rng.uniform(40, 460, 33)
    lms[:, 2] = rng.uniform(-50, 50, 33)
    lms[:, 3] = rng.uniform(0.6, 1.0, 33)
    return lms


def _as_seen_mirrored(lms: np.ndarray) -> np.ndarray:
    """What a detector reports on the mirrored photo for a person with landmarks `lms`."""
    out = lms[list(BLAZEPOSE_MIRROR)].copy()
    out[:, 0] = W - out[:, 0]
    return out


def test_mirror_table_is_an_involution_that_swaps_sides():
    m = np.array(BLAZEPOSE_MIRROR)
    assert (m[m] == np.arange(33)).all()
    assert m[11] == 12 and m[23] == 24 and m[0] == 0  # shoulders and hips swap, the nose stays


def test_unmirror_undoes_the_mirrored_view():
    lms = _landmarks(0)
    assert np.allclose(unmirror(_as_seen_mirrored(lms), W), lms)
    world = _landmarks(1)
    flipped_world = world[list(BLAZEPOSE_MIRROR)] * [-1, 1, 1, 1]
    assert np.allclose(unmirror(flipped_world, None), world)


def test_match_finds_a_swap_and_refuses_another_body():
    lms = _landmarks(2)
    near = lms + np.random.default_rng(3).normal(0, 2, lms.shape)
    assert match_flipped(lms, near, 0.1) is False
    assert match_flipped(lms, near[list(BLAZEPOSE_MIRROR)], 0.1) is True
    elsewhere = lms.copy()
    elsewhere[:, :2] += 200
    assert match_flipped(lms, elsewhere, 0.1) is None


def _fake_detector(monkeypatch, plain: np.ndarray, mirrored: np.ndarray | None):
    def detect(rgb, cfg):
        is_mirrored = rgb[0, 0, 0] == 1  # the test photo's left edge is marked
        if not is_mirrored:
            return plain, None
        if mirrored is None:
            raise Rejected("no person found by the pose detector")
        return mirrored, None

    monkeypatch.setattr(pose_mod, "_detect_once", detect)
    photo = np.zeros((500, W, 3), np.uint8)
    photo[:, -1] = 1  # mirrored, the marked column comes first
    return photo


@pytest.mark.parametrize("swapped", [False, True])
def test_detections_are_averaged_side_to_side(monkeypatch, swapped):
    truth = _landmarks(4)
    noise = np.random.default_rng(5).normal(0, 3, (2, 33, 4)) * [1, 1, 0, 0]
    plain, other = truth + noise[0], truth + noise[1]
    seen = _as_seen_mirrored(other)
    if swapped:  # the detector swapped the person's sides on the mirrored photo
        seen = seen[list(BLAZEPOSE_MIRROR)]
    photo = _fake_detector(monkeypatch, plain, seen)
    lms, _ = detect_body(photo, PoseConfig(flip_test=True))
    assert np.allclose(lms, (plain + other) / 2)
    plain_only, _ = detect_body(photo, PoseConfig())
    assert np.allclose(plain_only, plain)


def test_a_failed_or_different_mirrored_detection_leaves_the_plain_one(monkeypatch):
    plain = _landmarks(6)
    photo = _fake_detector(monkeypatch, plain, None)
    assert np.allclose(detect_body(photo, PoseConfig(flip_test=True))[0], plain)
    other = _landmarks(7)
    other[:, 1] += 300
    photo = _fake_detector(monkeypatch, plain, _as_seen_mirrored(other))
    assert np.allclose(detect_body(photo, PoseConfig(flip_test=True))[0], plain)


def test_flip_test_on_a_real_photo_is_mirror_symmetric(astronaut):
    """The averaged detection of the mirrored photo, mapped back, is the photo's own: both see
    the same two views. A plain detection has no such symmetry."""
    flip = PoseConfig(flip_test=True)
    lms, _ = detect_body(astronaut, flip)
    mirrored, _ = detect_body(np.ascontiguousarray(astronaut[:, ::-1]), flip)
    back = unmirror(mirrored, astronaut.shape[1])
    assert np.abs(back[:, :2] - lms[:, :2]).max() < 1e-3
    plain, _ = detect_body(astronaut, PoseConfig())
    seen = (plain[:, 3] > 0.5) & (plain[:, 1] < astronaut.shape[0])
    assert 0 < np.linalg.norm(plain[seen, :2] - lms[seen, :2], axis=1).mean() < 10
