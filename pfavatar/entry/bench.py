"""Rule `bench`: one table of a benchmark set's subjects -> bench/<set>/ (table.md, table.csv, manifest.json)."""

import json
import time
from pathlib import Path

from pfavatar.entry import common
from pfavatar.evaluate.bench import bench_rows, to_csv, to_markdown
from pfavatar.io.atomic import atomic_dir, write_json, write_text


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--set", required=True, help="benchmark set name")
    p.add_argument("--subjects", required=True, help='JSON {subject: synthetic album name or null}')
    p.add_argument("--results", required=True, help="the results folder the figures are read from")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    common.start(args)
    started = time.time()
    subjects = json.loads(args.subjects)
    rows = bench_rows(Path(args.results), subjects)
    with atomic_dir(args.out) as tmp:
        write_text(tmp / "table.csv", to_csv(rows))
        write_text(tmp / "table.md", to_markdown(rows, f"bench {args.set}"))
        write_json(tmp / "manifest.json", common.manifest("bench", {"set": args.set, "subjects": subjects}, None, started))
    missing = sorted(c for c, v in rows[-1].items() if v is None)
    common.log.info("bench %s: %d subjects; n/a in the mean row: %s", args.set, len(subjects), ", ".join(missing) or "none")


if __name__ == "__main__":
    common.run(main)
