import numpy as np
import pytest

from pfavatar.errors import ConfigError
from pfavatar.preprocess.segment import (Rejected, SegmentConfig, make_segmenter, masked_rgba, segment_photo)


def test_real_photo_mask_covers_the_person(astronaut):
    cfg = SegmentConfig()
    mask = segment_photo(astronaut, None, make_segmenter(cfg), cfg)
    assert mask.dtype == bool and mask.shape == (512, 512)
    assert mask[120, 222] and mask[300, 200]  # face and chest
    assert not mask[20, 20] and not mask[100, 480]  # flag and shuttle background


def test_given_alpha_wins_over_the_model(astronaut):
    cfg = SegmentConfig()
    alpha = np.zeros((512, 512), np.float32)
    alpha[50:450, 100:300] = 1
    mask = segment_photo(astronaut, alpha, make_segmenter(cfg), cfg)
    assert mask.sum() == 400 * 200
    rgba = masked_rgba(astronaut, mask, 0)
    assert rgba.shape == (512, 512, 4) and rgba[10, 10, 3] == 0 and rgba[200, 200, 3] == 1


def test_two_equal_people_rejected(astronaut):
    cfg = SegmentConfig()
    with pytest.raises(Rejected, match="several people"):
        segment_photo(np.hstack([astronaut, astronaut]), None, make_segmenter(cfg), cfg)


def test_sam_backend_needs_a_real_local_folder(tmp_path):
    with pytest.raises(ConfigError, match="needs sam_path"):
        from pfavatar.config import from_dict

        from_dict(SegmentConfig, {"backend": "sam"}, prefix="segment")
    with pytest.raises(ConfigError, match="segment.sam_path: .* is not a folder"):
        make_segmenter(SegmentConfig(backend="sam", sam_path=str(tmp_path / "missing")))
