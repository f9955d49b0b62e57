"""``smokenav diagnose-validate``: the diagnoser run blind on generated logs with withheld effects."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from smokenav.core.errors import UsageError


def register(sub: Any) -> None:
    p = sub.add_parser(
        "diagnose-validate", help="validate the diagnosis blind on generated logs with withheld effects",
        description="Draw cases (a generated world of its own, a laser model, one or two catalogue effects at "
                    "magnitudes from their typical real ranges, a seed), simulate each with its effects and "
                    "diagnose it without being told them. --kind which: is the withheld effect ranked first, "
                    "its relative parameter error, the gap each mapper's ATE and kNN has between the log and "
                    "the twin closed by the fitted effect; pairs: two effects per case, scored by the selected "
                    "set; stages: the stage 'where' names. Writes DIR/cases.jsonl (a line per finished case: an "
                    "interrupted run resumes), DIR/summary.json, DIR/validation.md and DIR/manifest.json. "
                    "`smokenav report RESULTS` shows every RESULTS/validation/*/summary.json.",
        epilog="Example: smokenav diagnose-validate --kind which --trials 24 --seed 11 -o results/validation/which")
    p.add_argument("-o", "--output", type=Path, metavar="DIR", required=True, help="folder for the validation")
    p.add_argument("--kind", choices=("which", "pairs", "stages"), default="which", help="what is validated "
                   "(default which)")
    p.add_argument("--trials", type=int, default=24, help="cases drawn (default 24)")
    p.add_argument("--seed", type=int, default=11, help="seed of the draw (default 11; the defaults were set "
                   "on other worlds: see the README)")
    p.add_argument("--duration", type=float, default=90.0, help="seconds of each route (default 90)")
    p.add_argument("--world-model", choices=("segments", "grid"), default="segments",
                   help="the twin's world: the exact segments, or only the 0.05 m ground-truth map (default "
                   "segments)")
    p.add_argument("--mappers", default="karto,odometry", metavar="A,B",
                   help="which: mappers whose ATE and kNN gaps are closed (default karto,odometry)")
    p.add_argument("--effects", default="", metavar="A,B", help="which: only these effects (default all)")
    p.add_argument("--refine", type=int, default=1, metavar="N", help="which, pairs: effects refined by "
                   "simulation per case (default 1, as smokenav diagnose; 0: the direct estimates)")
    p.add_argument("--reference", choices=("truth", "estimate"), default="truth",
                   help="which: diagnose against the case's world and true path (default), or with neither, as "
                   "a real log without ground truth (the diagnoser estimates both with karto and gmapping; no "
                   "gaps are reported)")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="cases run at once (default: cores)")
    p.add_argument("--json", action="store_true", help="print summary.json as one line")
    p.set_defaults(func=_validate)


def _settings(args: argparse.Namespace) -> dict[str, Any]:
    return {"kind": args.kind, "trials": args.trials, "seed": args.seed, "duration_s": args.duration,
            "world_model": args.world_model, "mappers": args.mappers if args.kind == "which" else "",
            "effects": args.effects if args.kind == "which" else "",
            "refine": args.refine if args.kind != "stages" else 0,
            # only when not the default, so that a folder validated before the option resumes
            **({"reference": args.reference} if args.kind == "which" and args.reference != "truth" else {})}


def _check(args: argparse.Namespace) -> None:
    from smokenav.diagnose.validate import WHICH_NAMES

    if args.trials < 1:
        raise UsageError(f"--trials {args.trials}: must be at least 1")
    if args.duration <= 0:
        raise UsageError(f"--duration {args.duration}: must be positive")
    if args.refine < 0:
        raise UsageError(f"--refine {args.refine}: must be 0 or more")
    if args.jobs < 1:
        raise UsageError(f"--jobs {args.jobs}: must be at least 1")
    if args.reference != "truth" and args.kind != "which":
        raise UsageError(f"--reference {args.reference}: only with --kind which")
    for e in (x for x in args.effects.split(",") if x):
        if e not in WHICH_NAMES:
            raise UsageError(f"--effects: {e!r} is not one of {', '.join(WHICH_NAMES)}")
    out: Path = args.output
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out}: exists and is not a folder")
    probe = out
    while not probe.exists():
        probe = probe.parent
    if not os.access(probe, os.W_OK | os.X_OK):
        raise UsageError(f"{out}: {probe} is not writable")
    if args.kind == "which" and args.mappers:
        from smokenav.algorithms.plugins import default_registry

        reg = default_registry()
        for m in (x for x in args.mappers.split(",") if x):
            reg.load("mapper", m)  # an unknown or broken plugin fails here, before the long work


def _case_list(args: argparse.Namespace) -> list[Any]:
    from smokenav.diagnose.validate import cases, pair_cases, which_cases

    if args.kind == "which":
        return list(which_cases(args.trials, args.seed, [e for e in args.effects.split(",") if e] or None))
    if args.kind == "pairs":
        return list(pair_cases(args.trials, args.seed))
    return list(cases(args.trials, args.seed))


def _init_worker(parent: int) -> None:
    from smokenav.core.proc import die_with_parent

    die_with_parent(parent)


def _run(kind: str, case: Any, duration: float, mappers: tuple[str, ...], world_model: str, refine: int,
         reference: str = "truth") -> dict[str, Any]:
    from smokenav.diagnose.validate import run_case, run_pair_case, run_which_case

    if kind == "which":
        return run_which_case(case, duration, mappers, world_model, refine, reference)
    if kind == "pairs":
        return run_pair_case(case, duration, world_model, refine)
    return run_case(case, world_model, duration)


def _validate(args: argparse.Namespace) -> int:
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait

    from smokenav.core.io import atomic_write_text
    from smokenav.core.manifest import write_manifest
    from smokenav.diagnose.valsummary import headline, markdown, summarise

    _check(args)
    out: Path = args.output
    settings = _settings(args)
    out.mkdir(parents=True, exist_ok=True)
    sfile = out / "settings.json"
    if sfile.exists():
        old = json.loads(sfile.read_text())
        if old != settings:
            raise UsageError(f"{out}: holds a validation with other settings ({sfile}); use another folder")
    else:
        atomic_write_text(sfile, json.dumps(settings, sort_keys=True) + "\n")
    rows_file = out / "cases.jsonl"
    done: dict[str, dict[str, Any]] = {}
    if rows_file.exists():
        lines = rows_file.read_text(encoding="utf-8").splitlines()
        for n, line in enumerate(lines, 1):
            try:
                row = json.loads(line)
                done[str(row["case"])] = row
            except (ValueError, KeyError, TypeError):
                if n < len(lines):
                    raise UsageError(f"{rows_file}: line {n}: not a case row") from None
                # the last line cut by an interrupt: drop it, that case is run again
                atomic_write_text(rows_file, "".join(x + "\n" for x in lines[:-1]))
    all_cases = _case_list(args)
    todo = [c for c in all_cases if c.name not in done]
    mappers = tuple(m for m in args.mappers.split(",") if m) if args.kind == "which" else ()
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(all_cases), initial=len(all_cases) - len(todo), desc=f"validate {args.kind}",
                   unit="case", file=sys.stderr)
    if todo:
        with open(rows_file, "a", encoding="utf-8") as sink, ProcessPoolExecutor(
                max_workers=min(args.jobs, len(todo)), initializer=_init_worker, initargs=(os.getpid(),)) as pool:
            pending: set[Future[dict[str, Any]]] = {
                pool.submit(_run, args.kind, c, args.duration, mappers, args.world_model, args.refine,
                            args.reference) for c in todo}
            try:
                while pending:
                    finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for f in finished:
                        row = f.result()
                        done[str(row["case"])] = row
                        sink.write(json.dumps(row, default=float) + "\n")
                        sink.flush()
                        if bar is not None:
                            bar.update(1)
            except BaseException:
                for f in pending:
                    f.cancel()
                for proc in list(getattr(pool, "_processes", {}).values()):
                    proc.kill()  # a case takes minutes: do not wait for the running ones
                raise
    if bar is not None:
        bar.close()
    rows = [done[c.name] for c in all_cases]
    s = summarise(args.kind, rows)
    body = {"schema": "smokenav.validation", "version": 1, "settings": settings, "summary": s.as_dict()}
    atomic_write_text(out / "summary.json", json.dumps(body, sort_keys=True, default=float) + "\n")
    atomic_write_text(out / "validation.md", markdown(s, rows, settings))
    write_manifest(out / "manifest.json", {"kind": "diagnose-validate", **settings,
                                           "files": ["settings.json", "cases.jsonl", "summary.json", "validation.md"]})
    if args.json:
        print(json.dumps(body, sort_keys=True, default=float))
    else:
        print(headline(s))
        print(f"validation: {out / 'validation.md'}")
    return 0
