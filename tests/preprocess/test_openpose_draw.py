import numpy as np

from pfavatar.pose import openpose as op


def full_skeleton(scale=1.0):
    pts = np.array([
        [256, 90], [256, 150], [206, 150], [186, 230], [176, 300], [306, 150], [326, 230], [336, 300],
        [226, 300], [221, 400], [216, 490], [286, 300], [291, 400], [296, 490], [246, 80], [266, 80],
        [231, 90], [281, 90],
    ], dtype=float) * scale
    return np.hstack([pts, np.ones((18, 1))])


def test_skeleton_uses_exactly_the_convention_colours():
    img = op.draw_skeleton(full_skeleton(), 512, 512)
    colours = {tuple(c) for c in img.reshape(-1, 3)}
    assert colours <= op.palette(with_hands=False)
    for i in range(len(op.LIMBS)):
        assert tuple(int(c * 0.6) for c in op.COLORS[i]) in colours, f"limb {i} missing"
    for j in range(op.NUM_KEYPOINTS):
        assert op.COLORS[j] in colours, f"joint {j} missing"


def test_missing_joint_and_its_limbs_are_not_drawn():
    kp = full_skeleton()
    kp[4, 2] = 0  # right wrist missing: joint 4 and limb (3,4) vanish
    colours = {tuple(c) for c in op.draw_skeleton(kp, 512, 512).reshape(-1, 3)}
    assert op.COLORS[4] not in colours
    assert tuple(int(c * 0.6) for c in op.COLORS[3]) not in colours  # limb index 3 is (3, 4)
    assert op.COLORS[3] in colours


def test_widths_scale_with_resolution():
    small = op.draw_skeleton(full_skeleton(0.5), 256, 256)
    large = op.draw_skeleton(full_skeleton(2.0), 1024, 1024)
    ratio = (large.max(axis=2) > 0).sum() / (small.max(axis=2) > 0).sum()
    assert 12 < ratio < 20  # area grows ~16x when everything (widths included) scales 4x


def test_hands_drawn_in_hand_colours():
    hand = np.zeros((21, 3))
    hand[:, 0] = 150 + np.arange(21) * 3
    hand[:, 1] = 300 + (np.arange(21) % 5) * 6
    hand[:, 2] = 1
    img = op.draw_skeleton(np.zeros((18, 3)), 512, 512, hands=(hand, None))
    colours = {tuple(c) for c in img.reshape(-1, 3)} - {(0, 0, 0)}
    assert op.HAND_POINT_COLOR in colours
    assert colours <= set(op.HAND_EDGE_COLORS) | {op.HAND_POINT_COLOR}
