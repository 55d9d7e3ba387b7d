import numpy as np

from pfavatar.avatar.outputs import read_rgb, summary_page


def test_summary_page_lays_out_every_section_in_order(tmp_path):
    """Each section (album, sample grid, renders, GT, loss curves, figures) appears, top to bottom."""
    solid = lambda h, w, c: np.broadcast_to(np.asarray(c, np.float32), (h, w, 3)).copy()  # noqa: E731
    colours = {"album": (1, 0, 0), "samples": (0, 1, 0), "renders": (0, 0, 1), "gt": (1, 1, 0), "curves": (1, 0, 1)}
    path = tmp_path / "summary.png"
    summary_page(path, [solid(64, 48, colours["album"])] * 3, solid(100, 300, colours["samples"]),
                 [solid(64, 64, colours["renders"])] * 4, [solid(64, 64, colours["gt"])] * 4,
                 solid(200, 3000, colours["curves"]), ["line one", "PSNR 20.00 dB"], width=800)
    out = read_rgb(path)
    assert out.shape[1] == 800
    rows = {}
    for name, c in colours.items():
        hit = np.all(np.abs(out - np.asarray(c, np.float32)) < 0.02, axis=2)
        ys = np.nonzero(hit.sum(axis=1) > 20)[0]
        assert len(ys), f"{name} missing"
        rows[name] = (ys.min(), ys.max())
    order = list(colours)
    for a, b in zip(order, order[1:]):
        assert rows[a][1] < rows[b][0], (a, b, rows)
    text = out[rows["curves"][1] + 1:]
    assert (text.mean(axis=2) < 0.3).sum() > 100  # the figure lines are drawn below the curves
