"""What a blind validation found: the rows of :mod:`.validate`'s cases summed up against the issue's targets.

Three kinds of validation, each over cases whose effect the diagnoser is not told:

- ``stages``: "where", one effect (or none) per case; right when the stage ranked first is the effect's.
- ``which``: one effect per case; the top effect is the withheld one (top-1), the median relative parameter
  error of the right ones, and the median gap closed, 1 - |gap after| / |gap before|, over the mapper gaps
  above run-to-run noise (:data:`GAP_FLOOR`).
- ``pairs``: two effects from two stages per case; how many of the withheld effects the selected set holds,
  and how many it holds that were not withheld.

Only *observable* cases count (an effect seen only through a statistic the log cannot give, e.g. a lag on a
route that never turns, is reported apart).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

Kind = Literal["stages", "which", "pairs"]
KINDS: tuple[Kind, ...] = ("which", "pairs", "stages")

# a gap below these is the run-to-run noise of a mapper between two simulations, not a gap to close
GAP_FLOOR = {"ate_m": 0.01, "knn_cells": 0.5, "relations_m": 0.01}

# the diagnosis issue's targets for "which" over at least 20 blind single-effect logs
TARGET_TOP1 = 0.9
TARGET_PARAM_ERROR = 0.2
TARGET_GAP_CLOSED = 0.8


@dataclass(frozen=True, slots=True)
class Summary:
    kind: Kind
    cases: int  # rows summed
    observable: int  # of them, cases whose effect the log can show
    right: int  # stages: stage named right; which: top-1 right; pairs: withheld effects found
    out_of: int  # what ``right`` counts out of (pairs: observable withheld effects)
    median_param_error: float  # which, pairs: over the right ones (NaN when none)
    median_gap_closed: float  # which: over the mapper gaps above GAP_FLOOR (NaN when none)
    gaps: int  # which: the gaps counted
    extra: int  # pairs: selected effects that were not withheld; stages: false alarms on effect-free logs
    on_edge: int = 0  # which: observable cases whose named effect's fit ended on the edge of its range
    on_edge_wrong: int = 0  # which: of them, those where the named effect is not the withheld one

    @property
    def rate(self) -> float:
        return self.right / self.out_of if self.out_of else math.nan

    def meets_targets(self) -> bool | None:
        """The issue's targets (which only; None for the other kinds): top-1 >= 90 %, median parameter error
        <= 20 %, median gap closed >= 80 %, over at least 20 observable cases."""
        if self.kind != "which":
            return None
        return bool(self.observable >= 20 and self.rate >= TARGET_TOP1
                    and self.median_param_error <= TARGET_PARAM_ERROR
                    and self.median_gap_closed >= TARGET_GAP_CLOSED)

    def as_dict(self) -> dict[str, Any]:
        return {**asdict(self), "rate": self.rate, "meets_targets": self.meets_targets()}


def _median(xs: Sequence[float]) -> float:
    return float(np.median(xs)) if len(xs) else math.nan


def gaps_closed(rows: Sequence[dict[str, Any]]) -> list[float]:
    out = []
    for r in rows:
        for name, g in (r.get("gaps") or {}).items():
            b, a = float(g["before"]), float(g["after"])
            if math.isfinite(b) and math.isfinite(a) and abs(b) >= GAP_FLOOR[name.rpartition("/")[2]]:
                out.append(1.0 - abs(a) / abs(b))
    return out


def summarise(kind: Kind, rows: Sequence[dict[str, Any]]) -> Summary:
    """The summary of ``rows`` (as :mod:`.validate`'s ``run_*case`` functions return them)."""
    if kind == "which":
        seen = [r for r in rows if r["observable"]]
        ok = [r for r in seen if r["ok"]]
        errs = [float(np.median(list(r["param_error"].values()))) for r in ok if r["param_error"]]
        closed = gaps_closed(seen)
        edge = [r for r in seen if r.get("on_bound")]
        return Summary(kind, len(rows), len(seen), len(ok), len(seen), _median(errs), _median(closed), len(closed), 0,
                       len(edge), sum(1 for r in edge if not r["ok"]))
    if kind == "pairs":
        seen = [(r, i) for r in rows for i in range(len(r["effects"])) if r["observable"][i]]
        found = [(r, i) for r, i in seen if r["found"][i]]
        errs = [float(np.median(list(r["param_error"][r["effects"][i]].values())))
                for r, i in found if r["param_error"].get(r["effects"][i])]
        return Summary(kind, len(rows), sum(1 for r in rows if any(r["observable"])), len(found), len(seen),
                       _median(errs), math.nan, 0, sum(len(r["extra"]) for r in rows))
    seen = [r for r in rows if r["observable"]]
    false_alarms = sum(1 for r in seen if not r["stage"] and r["named"])
    return Summary(kind, len(rows), len(seen), sum(1 for r in seen if r["ok"]), len(seen), math.nan, math.nan, 0,
                   false_alarms)


def _pct(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{100 * x:.1f} %"


def headline(s: Summary) -> str:
    """The summary in one line."""
    if s.kind == "which":
        verdict = {True: "meets", False: "misses"}[bool(s.meets_targets())]
        return (f"which: top-1 {s.right}/{s.out_of} ({_pct(s.rate)}), median parameter error "
                f"{_pct(s.median_param_error)}, median gap closed {_pct(s.median_gap_closed)} over {s.gaps} gaps "
                f"({s.cases - s.observable} cases not observable); {verdict} the targets")
    if s.kind == "pairs":
        return (f"pairs: withheld effects selected {s.right}/{s.out_of}, {s.extra} selected that were not withheld, "
                f"median parameter error {_pct(s.median_param_error)}")
    return f"stages: named right {s.right}/{s.out_of} observable cases, {s.extra} false alarms on effect-free logs"


def markdown(s: Summary, rows: Sequence[dict[str, Any]], settings: dict[str, Any]) -> str:
    """validation.md: the settings, the summary against the targets, and one line per case."""
    lines = [f"# Blind validation ({s.kind})", "",
             "Settings: " + ", ".join(f"`{k}`={v}" for k, v in settings.items()), "", headline(s), ""]
    if s.kind == "which":
        lines += ["| measure | result | target |", "|---|---|---|",
                  f"| top-1 (withheld effect ranked first) | {s.right}/{s.out_of} ({_pct(s.rate)}) | ≥ 90 % |",
                  f"| median relative parameter error | {_pct(s.median_param_error)} | ≤ 20 % |",
                  f"| median gap closed ({s.gaps} mapper gaps above noise) | {_pct(s.median_gap_closed)} | ≥ 80 % |",
                  f"| cases / observable | {s.cases} / {s.observable} | ≥ 20 observable |", "",
                  (f"Named with a fitted parameter on the edge of its range (*edge*: the diagnosis says so and calls "
                   f"the attribution doubtful): {s.on_edge} of {s.observable} cases, {s.on_edge_wrong} of them "
                   "wrong."), ""]
        lines += ["| case | withheld | named | parameters | parameter error | share |", "|---|---|---|---|---|---|"]
        for r in rows:
            err = ", ".join(f"{k} {_pct(v)}" for k, v in r["param_error"].items()) or "–"
            par = ", ".join(f"{k}={v:.4g}" + (" (edge)" if k in r.get("on_bound", ()) else "")
                            for k, v in r["params"].items())
            tag = "" if r["observable"] else " (not observable)"
            lines.append(f"| {r['case']}{tag} | {r['effect']} | {r['named'] or '–'} | {par} | {err} | "
                         f"{r['share']:.2f} |")
    elif s.kind == "pairs":
        lines += [f"Withheld effects in the selected set: **{s.right}/{s.out_of}**; effects selected that were not "
                  f"withheld: {s.extra}; median relative parameter error {_pct(s.median_param_error)}.", "",
                  "| case | withheld | selected | found |", "|---|---|---|---|"]
        for r in rows:
            lines.append(f"| {r['case']} | {', '.join(r['effects'])} | {', '.join(r['selected']) or '–'} | "
                         f"{sum(r['found'])}/{len(r['found'])} |")
    else:
        lines += [f"Stage named right: **{s.right}/{s.out_of}** observable cases; false alarms on effect-free "
                  f"logs: {s.extra}.", "", "| case | expected | named |", "|---|---|---|"]
        for r in rows:
            lines.append(f"| {r['case']} | {r['stage'] or 'none'} | {r['named'] or 'none'} |")
    return "\n".join(lines) + "\n"
