"""Album reading: every format a phone or an editor produces, and every way a file is bad."""

import numpy as np
import OpenImageIO as oiio
import pytest
from PIL import Image

from pfavatar.io.photos import UnusableImage, list_album, read_album_image


def oiio_write(path, arr, fmt=oiio.UINT8, attrs=None):
    spec = oiio.ImageSpec(arr.shape[1], arr.shape[0], 1 if arr.ndim == 2 else arr.shape[2], fmt)
    for k, v in (attrs or {}).items():
        spec.attribute(k, v)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec), out.geterror()
    out.write_image(np.ascontiguousarray(arr if arr.ndim == 3 else arr[..., None]))
    out.close()


@pytest.fixture(scope="module")
def photo(astronaut):
    return astronaut.astype(np.float32) / 255.0


@pytest.mark.parametrize("name,fmt,tol", [
    ("p.jpg", oiio.UINT8, 0.02), ("p.png", oiio.UINT8, 0.003), ("p16.tif", oiio.UINT16, 0.001),
    ("p8.tif", oiio.UINT8, 0.003), ("p.webp", oiio.UINT8, 0.02), ("p.gif", oiio.UINT8, 0.05),
])
def test_rgb_formats(tmp_path, photo, name, fmt, tol):
    oiio_write(tmp_path / name, photo, fmt)
    img = read_album_image(tmp_path / name, 4096)
    assert img.rgb.shape == photo.shape and img.rgb.dtype == np.float32
    assert np.abs(img.rgb - photo).mean() < tol
    assert img.alpha is None


def test_exr_linear_is_encoded_to_srgb(tmp_path, photo):
    linear = np.where(photo <= 0.04045, photo / 12.92, ((photo + 0.055) / 1.055) ** 2.4).astype(np.float32)
    oiio_write(tmp_path / "p.exr", linear, oiio.HALF)
    assert np.abs(read_album_image(tmp_path / "p.exr", 4096).rgb - photo).mean() < 0.005


def test_grayscale_becomes_rgb(tmp_path, photo):
    oiio_write(tmp_path / "g.png", photo[..., 1])
    img = read_album_image(tmp_path / "g.png", 4096)
    assert img.rgb.shape == photo.shape
    assert np.allclose(img.rgb[..., 0], img.rgb[..., 2]) and np.abs(img.rgb[..., 0] - photo[..., 1]).mean() < 0.003


def test_cmyk_jpeg(tmp_path, astronaut, photo):
    Image.fromarray(astronaut).convert("CMYK").save(tmp_path / "c.jpg", quality=95)
    img = read_album_image(tmp_path / "c.jpg", 4096)
    assert np.abs(img.rgb - photo).mean() < 0.03


def test_alpha_is_a_given_mask_and_colour_stays_unpremultiplied(tmp_path, photo):
    rgba = np.dstack([photo, np.zeros(photo.shape[:2], np.float32)])
    rgba[100:400, 150:350, 3] = 1.0
    oiio_write(tmp_path / "a.png", rgba)
    img = read_album_image(tmp_path / "a.png", 4096)
    assert img.alpha is not None and abs(img.alpha.mean() - 300 * 200 / 512**2) < 1e-3
    assert np.abs(img.rgb - photo).mean() < 0.003


@pytest.mark.parametrize("orientation,op", [
    (3, lambda a: a[::-1, ::-1]), (6, lambda a: np.rot90(a, -1)), (8, lambda a: np.rot90(a, 1)),
    (2, lambda a: a[:, ::-1]),
])
def test_exif_orientation_applied(tmp_path, photo, orientation, op):
    src = photo[:300]
    oiio_write(tmp_path / "o.jpg", src, attrs={"Orientation": orientation})
    img = read_album_image(tmp_path / "o.jpg", 4096)
    assert img.rgb.shape == op(src).shape
    assert np.abs(img.rgb - op(src)).mean() < 0.02


def test_large_images_downscaled(tmp_path, photo):
    big = np.tile(photo, (4, 6, 1))  # 2048 x 3072
    oiio_write(tmp_path / "big.png", big)
    img = read_album_image(tmp_path / "big.png", 1024)
    assert img.rgb.shape == (683, 1024, 3) and img.original_size == (3072, 2048)


@pytest.mark.parametrize("make,reason", [
    (lambda p, b: p.write_bytes(b""), "empty file"),
    (lambda p, b: p.write_bytes(b[: len(b) // 2]), "truncated"),
    (lambda p, b: p.write_bytes(b"just some text, not pixels"), "not a readable image"),
])
def test_unusable_files(tmp_path, astronaut, make, reason):
    good = tmp_path / "good.jpg"
    Image.fromarray(astronaut).save(good)
    bad = tmp_path / "bad.jpg"
    make(bad, good.read_bytes())
    with pytest.raises(UnusableImage, match=reason):
        read_album_image(bad, 4096)


def test_hidden_files_and_folders_skipped(tmp_path):
    for rel in ("a.jpg", ".b.jpg", ".thumbs/c.jpg", "sub/d.png"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_bytes(b"x")
    assert [p.relative_to(tmp_path).as_posix() for p in list_album(tmp_path)] == ["a.jpg", "sub/d.png"]
