"""Rule `prep`: the training samples index, the subject's report and contact sheet -> prep/<subject>/."""

import json
import time
from pathlib import Path

from pfavatar.entry import common
from pfavatar.io.atomic import atomic_dir, write_json, write_text
from pfavatar.io.images import read_png, write_png
from pfavatar.preprocess.contact_sheet import contact_sheet
from pfavatar.preprocess.report import read_report


def rejection_table(ingest: dict, stages: list[dict]) -> dict[str, dict]:
    """{album file: {stage, reason}} over all stages (later stages report image ids)."""
    table = {f: {"stage": "ingest", "reason": r} for f, r in ingest["rejected"].items()}
    for st in stages:
        for iid, reason in st["rejected"].items():
            table[ingest["sources"][iid]["file"]] = {"stage": st["stage"], "reason": reason}
    return dict(sorted(table.items()))


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--subject", required=True)
    p.add_argument("--token", required=True)
    p.add_argument("--class-word", required=True)
    for name in ("ingest", "segment", "pose", "crops", "captions", "out"):
        p.add_argument(f"--{name}", required=True)
    args = p.parse_args(argv)
    common.start(args)
    started = time.time()
    ingest, seg, pose, crops = (Path(getattr(args, n)) for n in ("ingest", "segment", "pose", "crops"))
    captions = json.loads(Path(args.captions).read_text())
    reports = [read_report(d) for d in (ingest, seg, pose)]
    samples, rows = [], []
    for iid in reports[2]["kept"]:
        samples.append({"id": iid, "kind": "photo", "source": iid, "image": f"{ingest}/images/{iid}.png",
                        "mask": f"{seg}/masks/{iid}.png", "rgba": f"{seg}/rgba/{iid}.png",
                        "pose_map": f"{pose}/maps/{iid}.png", "keypoints": f"{pose}/keypoints/{iid}.json"})
    for c in read_report(crops)["crops"]:
        cid = c["id"]
        samples.append({"id": cid, "kind": "head", "source": c["source"], "image": f"{crops}/images/{cid}.png",
                        "mask": f"{crops}/masks/{cid}.png", "rgba": f"{crops}/rgba/{cid}.png",
                        "pose_map": f"{crops}/maps/{cid}.png", "keypoints": f"{crops}/keypoints/{cid}.json"})
    for s in samples:
        s["caption"] = captions[s["id"]]
        image = read_png(s["image"])
        s["height"], s["width"] = image.shape[:2]
        rows.append({"image": image, "mask": read_png(s["mask"], "gray"), "skeleton": read_png(s["pose_map"]),
                     "title": f"{s['id']} ({s['kind']}, from {reports[0]['sources'][s['source']]['file']})",
                     "caption": s["caption"]})
    rejected = rejection_table(reports[0], reports[1:])
    report = {"subject": args.subject, "album": reports[0]["album"], "files": reports[0]["files"],
              "usable_photos": len(reports[2]["kept"]), "head_crops": len(samples) - len(reports[2]["kept"]),
              "rejected": rejected}
    lines = [f"pfavatar preprocessing report: {args.subject}", f"album: {report['album']}",
             f"files: {report['files']}  usable photos: {report['usable_photos']}  head crops: {report['head_crops']}",
             "", f"rejected ({len(rejected)}):"]
    lines += [f"  {f}: {r['reason']} [{r['stage']}]" for f, r in rejected.items()] or ["  none"]
    with atomic_dir(args.out) as tmp:
        write_json(tmp / "samples.json", {"subject": args.subject, "token": args.token,
                                          "class_word": args.class_word, "samples": samples})
        write_json(tmp / "report.json", report)
        write_text(tmp / "report.txt", "\n".join(lines) + "\n")
        write_png(tmp / "contact_sheet.png", contact_sheet(rows))
        write_json(tmp / "manifest.json", common.manifest("prep", {"subject": args.subject}, None, started))
    common.log.info("prep: %d samples, %d rejected files", len(samples), len(rejected))


if __name__ == "__main__":
    common.run(main)
