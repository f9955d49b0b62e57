"""Out of sample: effects fitted on the first half of a log, the gap they close on the second half.

``python -m smokenav.diagnose.halves LOG [--relations FILE] [--mappers karto,gmapping] -o DIR`` cuts LOG at
the middle scan, diagnoses the first half (the effect set it fits), then diagnoses the second half with those
effects given rather than fitted, and reports each mapper's gap on the second half before and after them. A
diagnosis that closes the gap only on the data it was fitted to has fitted noise.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from smokenav.core.io import atomic_write_text

from .valsummary import GAP_FLOOR


def main(argv: list[str] | None = None) -> int:
    from smokenav.datasets.open import open_log
    from smokenav.datasets.registry import DatasetRegistry

    from .diagnosis import diagnose

    ap = argparse.ArgumentParser(prog="python -m smokenav.diagnose.halves", description=__doc__.split("\n\n")[0])
    ap.add_argument("log", metavar="LOG")
    ap.add_argument("--relations", type=Path, metavar="FILE")
    ap.add_argument("--world", metavar="NAME", help="one of our worlds as the ground truth")
    ap.add_argument("--mappers", default="karto,gmapping")
    ap.add_argument("--data", metavar="DIR", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fitted", default="", metavar="SPEC;SPEC",
                    help="the first half's effects, from an earlier run (skips the first half's diagnosis)")
    ap.add_argument("-o", "--output", type=Path, required=True, metavar="DIR")
    args = ap.parse_args(argv)
    if args.relations is not None and not args.relations.is_file():
        ap.error(f"{args.relations}: relations file not found")
    args.output.mkdir(parents=True, exist_ok=True)
    log = open_log(args.log, registry=DatasetRegistry.default(args.data))
    s = log.scan_stamps_ns
    mid = int(s[len(s) // 2])
    first, second = log.time_window(int(s[0]), mid), log.time_window(mid + 1, int(s[-1]))
    say = lambda m: print(f"  {m}", file=sys.stderr, flush=True)
    print(f"first half: {len(first)} scans, {first.duration_s:.0f} s", file=sys.stderr)
    d1 = None
    if args.fitted:
        specs = tuple(x for x in args.fitted.split(";") if x)
    else:
        d1 = diagnose(first, world=args.world, relations=args.relations, mappers=(), seed=args.seed, progress=say)
        specs = d1.effect_set.specs if d1.effect_set is not None and d1.effect_set.members else \
            ((d1.effects[0].candidate.spec,) if d1.effects and d1.effects[0].share > 0 else ())
    print(f"fitted on the first half: {' + '.join(specs) or 'nothing'}", file=sys.stderr)
    mappers = tuple(m for m in args.mappers.split(",") if m)
    out = {"log": args.log, "first_scans": len(first), "second_scans": len(second), "fitted_first_half": list(specs),
           "first_half": None if d1 is None else {
               "effects": [r.as_dict() for r in d1.effects],
               "effect_set": None if d1.effect_set is None else d1.effect_set.as_dict(), "verdict": list(d1.verdict)}}
    if specs:
        d2 = diagnose(second, world=args.world, relations=args.relations, mappers=mappers, seed=args.seed,
                      progress=say, given_effects=specs)
        out["second_half"] = {"gap": d2.as_dict()["gap"], "verdict": list(d2.verdict)}
    atomic_write_text(args.output / "halves.json", json.dumps(out, indent=2, sort_keys=True, default=float) + "\n")
    for m, g in (out.get("second_half") or {}).get("gap", {}).items():
        if g.get("error") or g["gap"] is None:
            print(f"{m}: no gap ({g.get('error') or 'not measured'})")
        elif abs(g["gap"]) < GAP_FLOOR.get(g["metric"], 0.0):
            print(f"{m}: second-half {g['metric']} gap {g['gap']:+.4f} is below {GAP_FLOOR[g['metric']]}: no gap to close")
        else:
            f = lambda v, spec: "n/a" if v is None else format(v, spec)
            print(f"{m}: second-half {g['metric']} gap {g['gap']:+.4f}; with the first half's top effect "
                  f"{f(g['after_top'], '+.4f')} (closed {f(g['closed_top'], '.0%')}), with its set "
                  f"{f(g['after_all'], '+.4f')} (closed {f(g['closed_all'], '.0%')})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
