import numpy as np

from pfavatar.avatar.outputs import read_rgb, summary_page


def test_summary_page_writes_one_png(tmp_path):
    rng = np.random.default_rng(0)
    img = lambda h, w: rng.random((h, w, 3)).astype(np.float32)  # noqa: E731
    path = tmp_path / "summary.png"
    summary_page(path, [img(64, 48)] * 3, img(100, 300), [img(64, 64)] * 4, [img(64, 64)] * 4, img(200, 3000),
                 ["line one", "PSNR 20.00 dB"], width=800)
    out = read_rgb(path)
    assert out.shape[1] == 800 and out.shape[0] > 600
    assert out.std() > 0.1  # not blank
