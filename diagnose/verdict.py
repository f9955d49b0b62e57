"""The verdict: each stage in plain words, most discrepant first."""

from __future__ import annotations

import math
from collections.abc import Mapping

from .compare import Statistic

_SCALE = {"m": (1.0, "m"), "rad": (1.0, "rad"), "s": (1.0, "s"), "1": (100.0, "%"), "rad/m": (1.0, "rad/m"),
          "m/sqrt(m+rad)": (1.0, "m/√(m+rad)"), "rad/sqrt(m+rad)": (1.0, "rad/√(m+rad)")}


def fmt(value: float, unit: str) -> str:
    k, u = _SCALE.get(unit, (1.0, unit))
    if not math.isfinite(value):
        return "n/a"
    return f"{value * k:+.3g} {u}"


def phrase(s: Statistic) -> str:
    half = (s.ci_high - s.ci_low) / 2 if math.isfinite(s.ci_high - s.ci_low) else math.nan
    k, u = _SCALE.get(s.unit, (1.0, s.unit))
    pm = f" ± {abs(half * k):.2g} {u}" if math.isfinite(half) else ""
    if s.name == "scan-odometry lag":
        d = s.difference
        side = "lag" if d > 0 else "lead"
        return f"scans {side} odometry by {abs(d):.3g} s{pm}"
    return f"{s.name} {fmt(s.real, s.unit)} (twin {fmt(s.twin, s.unit)}): difference {fmt(s.difference, s.unit)}{pm}"


def stage_sentence(stage: str, stats: list[Statistic]) -> str:
    if not stats:
        return f"{stage}: not measurable from this log"
    sig = sorted((s for s in stats if s.significant), key=lambda s: -s.score)
    if not sig:
        best = max(stats, key=lambda s: s.score)
        return (f"{stage}: matches the twin (largest difference: {best.name}, {fmt(best.difference, best.unit)}, "
                f"within {fmt(best.tolerance, best.unit).lstrip('+')} fidelity and its uncertainty)")
    return f"{stage}: " + "; ".join(phrase(s) for s in sig[:3])


def verdict(statistics: tuple[Statistic, ...], ranked: list[tuple[str, float, bool]]) -> list[str]:
    return [stage_sentence(st, [s for s in statistics if s.stage == st]) for st, _, _ in ranked]


def edge_warning(params: Mapping[str, float], edges: tuple[str, ...]) -> str:
    """The caution a named effect carries when its fit ended on the edge of a parameter's range
    (:mod:`.bounds`), to append to its line; empty when none did."""
    if not edges:
        return ""
    what = ", ".join(f"{k} = {params[k]:.4g}" for k in edges)
    return (f"; but its fit ended on the edge of the plausible range ({what}): the log asks for more of this "
            f"effect than is physical, so another cause, or one the catalogue lacks, is likelier")
