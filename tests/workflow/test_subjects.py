"""A folder of photos is a subject: no config entry needed; a missing one is refused clearly."""

import cv2

from support import planned_jobs, run_snakemake


def test_unconfigured_album_folder_plans_the_whole_chain(tmp_path, astronaut):
    album = tmp_path / "data" / "solo" / "images"
    album.mkdir(parents=True)
    cv2.imwrite(str(album / "IMG_1.jpg"), astronaut[:, :, ::-1])
    paths = tmp_path / "paths.yaml"
    paths.write_text(f"paths:\n  data: {tmp_path / 'data'}\n")
    proc = run_snakemake(tmp_path / "results", ["avatar/solo"], flags=("-n",), configfiles=(paths,))
    out = proc.stdout + proc.stderr
    assert planned_jobs(out) == {
        "ingest", "segment", "pose", "crops", "captions", "prep", "prior_poses", "priors",
        "controlbooth", "bodyfit", "boothavatar", "avatar",
    }
    assert "subject 'solo' has no entry in config/config.yaml; using the defaults (class word 'person'" in out
    assert "priors/person_" in out


def test_subject_without_album_or_entry_is_refused(tmp_path):
    paths = tmp_path / "paths.yaml"
    paths.write_text(f"paths:\n  data: {tmp_path / 'data'}\n")
    proc = run_snakemake(tmp_path / "results", ["avatar/nobody"], flags=("-n",), configfiles=(paths,), check=False)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0
    assert "nobody: no album folder" in out and "no subjects.nobody entry in config/config.yaml" in out
