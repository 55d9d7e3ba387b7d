"""Rule `bench`: one table of a benchmark set's subjects -> bench/<set>/ (table.md, table.csv, manifest.json)."""

import json
import time
from pathlib import Path

from pfavatar.entry import common
from pfavatar.evaluate.bench_table import bench_rows, to_csv, to_markdown
from pfavatar.io.atomic import atomic_dir, write_json, write_text


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--set", required=True, help="benchmark set name")
    p.add_argument("--subjects", required=True, help='JSON {subject: synthetic album name or null}')
    p.add_argument("--tracks", default="{}", help='JSON {track: {subject: {stage: output folder}}}; {} = the default outputs')
    p.add_argument("--results", required=True, help="the results folder the figures are read from")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    common.start(args)
    started = time.time()
    subjects = json.loads(args.subjects)
    tracks = json.loads(args.tracks)
    rows = bench_rows(Path(args.results), subjects, tracks or None)
    with atomic_dir(args.out) as tmp:
        write_text(tmp / "table.csv", to_csv(rows))
        write_text(tmp / "table.md", to_markdown(rows, f"bench {args.set}"))
        write_json(tmp / "manifest.json", common.manifest("bench", {"set": args.set, "subjects": subjects, "tracks": tracks}, None, started))
    for mean in (r for r in rows if r["subject"] == "mean"):
        missing = sorted(c for c, v in mean.items() if v is None and c != "track")
        common.log.info("bench %s%s: %d subjects; n/a in the mean row: %s", args.set, f" ({mean['track']})" * bool(mean["track"]),
                        len(subjects), ", ".join(missing) or "none")


if __name__ == "__main__":
    common.run(main)
