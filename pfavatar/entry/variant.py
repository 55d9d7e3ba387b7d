"""Rule `variant`: variants/<variant>/<subject>.json, the record the tables read: which output
each stage of this variant came from (a default path = shared with the default run)."""

import json

from pfavatar.entry import common
from pfavatar.io.atomic import write_json


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--variant", required=True)
    p.add_argument("--subject", required=True)
    p.add_argument("--routes", required=True, help="{stage: output path} as JSON")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    common.start(args)
    routes = json.loads(args.routes)
    shared = sorted(stage for stage, path in routes.items() if not path.startswith("variants/"))
    write_json(args.out, {"variant": args.variant, "subject": args.subject, "routes": routes, "shared": shared})
    common.log.info("variant %s of %s: shared stages %s", args.variant, args.subject, shared)


if __name__ == "__main__":
    common.run(main)
