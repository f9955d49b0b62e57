"""The physical range of the parameters the candidate effects carry, and which fitted value ends on its edge.

A fit that ends on an edge of the range did not find its optimum inside it: the log asks for more of the
effect than is plausible, so the effect is the wrong model or only part of the story, and its interval (the
Gauss–Newton covariance at an interior optimum, :mod:`.refine`) does not hold there (Self & Liang 1987 on
estimates at the boundary of the parameter space). The zero that bounds a magnitude from below (a noise's σ,
a probability) is not such an edge: there it means the component is absent, which is a valid answer.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

# physical bounds of the parameters the candidates carry (others are unbounded)
BOUNDS: dict[str, tuple[float, float]] = {
    "sigma0": (0.0, math.inf), "sigma1": (0.0, math.inf), "p": (0.0, 1.0), "p_grazing": (0.0, 1.0),
    "p_pass": (0.0, 1.0), "Ed": (0.5, 2.0), "Eb": (0.5, 2.0), "scale": (0.5, 2.0),
    "a1": (0.0, math.inf), "a2": (0.0, math.inf), "a3": (0.0, math.inf), "a4": (0.0, math.inf),
}
# the lower bounds that mean "absent" (a magnitude of zero), not the end of a plausible range
ABSENT = frozenset({"sigma0", "sigma1", "p", "p_grazing", "p_pass", "a1", "a2", "a3", "a4"})
# how near an edge counts as on it, as a share of the range (the trust-region solver keeps its iterates
# strictly inside, so a fit pressed against an edge stops a hair short of it)
EDGE_SHARE = 1e-3


def bound(name: str) -> tuple[float, float]:
    """The range of parameter ``name`` (unbounded where the catalogue gives none)."""
    return BOUNDS.get(name, (-math.inf, math.inf))


def on_bound(params: Mapping[str, float]) -> tuple[str, ...]:
    """The parameters whose value sits on an edge of its range that is not the absent value, in order."""
    out = []
    for k, v in params.items():
        lo, hi = bound(k)
        if not (math.isfinite(lo) and math.isfinite(hi)):
            span = max(abs(v), 1.0)
        else:
            span = hi - lo
        tol = EDGE_SHARE * span
        if (math.isfinite(lo) and k not in ABSENT and v <= lo + tol) or (math.isfinite(hi) and v >= hi - tol):
            out.append(k)
    return tuple(out)


def clip_interval(name: str, low: float, high: float) -> tuple[float, float]:
    """An interval cut to the parameter's range."""
    lo, hi = bound(name)
    return max(low, lo), min(high, hi)
