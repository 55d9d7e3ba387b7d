"""The one loss-log writer of the training stages: the same artifact names for every stage."""

import csv

from pfavatar.io.images import read_png
from pfavatar.io.loss_log import read_loss_log, write_loss_log


def test_every_stage_writes_the_same_files_with_its_own_terms(tmp_path):
    rows = [{"step": i, "loss": 1.0 / (i + 1), "rec": 0.5, "cppl": 0.0, "lr": 1e-4, "t": 500} for i in range(30)]
    write_loss_log(rows, tmp_path, "controlbooth")
    assert read_loss_log(tmp_path) == rows  # every logged figure kept
    with open(tmp_path / "loss_log.csv") as fh:
        table = list(csv.DictReader(fh))
    assert list(table[0]) == ["step", "loss", "rec", "cppl", "lr"] and len(table) == 30  # t is no loss term
    assert read_png(tmp_path / "loss_curves.png").shape[1] > 300

    avatar = tmp_path / "avatar"
    avatar.mkdir()
    write_loss_log([{"step": 0, "loss": 2.0, "sds": 1.5, "geo": 0.5, "res": 64}], avatar, "boothavatar")
    with open(avatar / "loss_log.csv") as fh:
        assert next(csv.reader(fh)) == ["step", "loss", "sds", "geo"]
    assert (avatar / "loss_curves.png").is_file()
