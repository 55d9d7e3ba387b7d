"""Rule `tables`: the paper's Tables 1-4 and a timing table over a set's subjects and every
variant -> tables/<set>/: table1..table4 and timing as .md, .csv and .tex (booktabs), all of them
in tables.md, and manifest.json."""

import json
import time
from pathlib import Path

from pfavatar.entry import common
from pfavatar.evaluate.tables import SetResults, build_tables, to_csv, to_latex, to_markdown
from pfavatar.io.atomic import atomic_dir, write_json


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--set", required=True, help="the set's name (captions)")
    p.add_argument("--subjects", required=True, help="JSON list of the set's subjects")
    p.add_argument("--variants", required=True, help="JSON list of the variants, in config order")
    p.add_argument("--backends", required=True, help="JSON {subject: diffusion.base_model}")
    p.add_argument("--tracks", default="[]", help="JSON list of the variants that are tracks (Table 5), among --variants")
    p.add_argument("--runs", required=True, help="JSON [stage runs with sharing, without] of the variants' stages")
    p.add_argument("--results", default=".", help="the results folder")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    common.start(args)
    started = time.time()
    res = SetResults(Path(args.results), tuple(json.loads(args.subjects)), tuple(json.loads(args.variants)),
                     tuple(json.loads(args.tracks)))
    backends = set(json.loads(args.backends).values())
    unavailable = {}
    for v in res.variants:
        for s in res.subjects:
            for stage in ("evaluate_samples", "evaluate_avatar"):
                unavailable.update((res.evaluation(v, s, stage) or {}).get("unavailable") or {})
    tables = build_tables(res, args.set, backends.pop() if len(backends) == 1 else ", ".join(sorted(backends)), unavailable,
                          tuple(json.loads(args.runs)))
    with atomic_dir(args.out) as tmp:
        for t in tables:
            (tmp / f"{t.name}.md").write_text(to_markdown(t))
            (tmp / f"{t.name}.csv").write_text(to_csv(t))
            (tmp / f"{t.name}.tex").write_text(to_latex(t))
        (tmp / "tables.md").write_text(f"# Tables of set `{args.set}`\n\n" + "\n".join(to_markdown(t) for t in tables))
        write_json(tmp / "manifest.json", common.manifest("tables", None, None, started, subjects=list(res.subjects),
                                                          variants=list(res.variants), unavailable=unavailable))
    common.log.info("tables of %s written (%d subjects x %d variants)", args.set, len(res.subjects), len(res.variants))


if __name__ == "__main__":
    common.run(main)
