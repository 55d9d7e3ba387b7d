"""A photo's EXIF focal length reaches the body fit as a focal length in pixels."""

import math

import numpy as np
import OpenImageIO as oiio

from pfavatar.entry.bodyfit import focal_px
from pfavatar.io.photos import read_album_image


def _jpeg(path, f35=None):
    spec = oiio.ImageSpec(160, 120, 3, "uint8")
    if f35:
        spec.attribute("Exif:FocalLengthIn35mmFilm", f35)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), spec)
    out.write_image(np.full((120, 160, 3), 128, np.uint8))
    out.close()
    return path


def test_exif_focal_is_read_and_converted(tmp_path):
    assert read_album_image(_jpeg(tmp_path / "a.jpg", 26), 1024).focal_35mm == 26.0
    assert read_album_image(_jpeg(tmp_path / "b.jpg"), 1024).focal_35mm is None
    # a 26 mm-equivalent lens on a 4:3 frame: about 65 degrees across the diagonal
    f = focal_px(26.0, 400, 300)
    assert math.isclose(2 * math.degrees(math.atan(250 / f)), 2 * math.degrees(math.atan(43.27 / 2 / 26)), rel_tol=1e-6)
    assert focal_px(None, 400, 300) is None
