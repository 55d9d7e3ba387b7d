"""Album file names of any kind (near the 255-byte limit, braces, unicode, spaces) never stop ingest."""

import json

import cv2

from support import run_snakemake


def test_odd_file_names_are_ingested(tmp_path, astronaut):
    album = tmp_path / "data" / "odd" / "images"
    album.mkdir(parents=True)
    bgr = astronaut[:, :, ::-1]
    names = ["a" * 250 + ".jpg", "photo {x} [1] $HOME.jpg", "фото 😀 ok.png", "semi;colon 'quote'.jpg"]
    for i, name in enumerate(names):
        assert cv2.imwrite(str(tmp_path / f"tmp{i}.png"), bgr if i % 2 else bgr[:, ::-1])
        (album / name).write_bytes((tmp_path / f"tmp{i}.png").read_bytes())
    cfg = tmp_path / "paths.yaml"
    cfg.write_text(f"paths:\n  data: {tmp_path / 'data'}\n")
    run_snakemake(tmp_path / "results", ["ingest/odd"], configfiles=(cfg,))
    report = json.loads((tmp_path / "results" / "ingest" / "odd" / "report.json").read_text())
    assert report["rejected"] == {} and len(report["kept"]) == 4
    assert all(len(i) <= 64 for i in report["kept"])
    assert sorted(s["file"] for s in report["sources"].values()) == sorted(names)
