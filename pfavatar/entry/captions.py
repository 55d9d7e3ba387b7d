"""Rule `captions`: one caption per photo and head crop -> captions/<subject>/captions.json."""

import json
import time
from pathlib import Path

from pfavatar.config import from_dict
from pfavatar.entry import common
from pfavatar.io.atomic import write_json
from pfavatar.io.images import read_png
from pfavatar.preprocess.captions import CaptionsConfig, compose, load_overrides, make_captioner
from pfavatar.preprocess.pose import record_arrays
from pfavatar.preprocess.report import read_report
from pfavatar.workflow_config import SubjectConfig


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--subject-params", required=True, help="the subject's settings as JSON")
    for name in ("ingest", "pose", "crops", "out"):
        p.add_argument(f"--{name}", required=True)
    p.add_argument("--overrides", default="", help="captions YAML file (optional)")
    args = p.parse_args(argv)
    common.start(args)
    cfg = common.parse_params(CaptionsConfig, args.params, "captions")
    subject = from_dict(SubjectConfig, json.loads(args.subject_params), prefix="subject")
    started = time.time()
    ingest, pose, crops = Path(args.ingest), Path(args.pose), Path(args.crops)
    sources = read_report(ingest)["sources"]
    overrides = load_overrides(Path(args.overrides)) if args.overrides else {}
    captioner = make_captioner(cfg)
    # A head crop takes its view phrase from its whole photo (a crop hides the shoulders).
    items = [(iid, "photo", ingest / "images", iid) for iid in read_report(pose)["kept"]]
    items += [(c["id"], "head", crops / "images", c["source"]) for c in read_report(crops)["crops"]]
    captions = {}
    for iid, kind, img_dir, source in items:
        stem = Path(sources[source]["file"]).stem
        key = stem if kind == "photo" else f"{stem}_head"
        if key in overrides:
            captions[iid] = overrides[key]
            continue
        body, _ = record_arrays(json.loads((pose / "keypoints" / f"{source}.json").read_text()))
        description = captioner.describe(read_png(img_dir / f"{iid}.png")) if captioner else ""
        captions[iid] = compose(cfg, subject.class_word, list(subject.attributes), body, kind, description)
    out = Path(args.out)
    write_json(out, captions)
    write_json(out.parent / "manifest.json", common.manifest("captions", cfg, None, started, subject=json.loads(args.subject_params)))


if __name__ == "__main__":
    common.run(main)
