"""Several effects at once: a selected set, and the gap attributed among its members.

Real logs carry several unmodelled effects together. The set is chosen by greedy forward selection with a
backward check (stepwise selection, Efroymson 1960) on the discrepancy the twin leaves: starting from the
best single candidate, the candidate whose addition removes the most discrepancy joins while it removes at
least :data:`MIN_GAIN`; then any member whose removal costs less than that leaves. The unit is the one the
statistics' scores are in (standard errors beyond tolerance), and :data:`MIN_GAIN` is the significance level
the stages use (z = 3), so an effect joins only if it explains at least one significant statistic's worth.

Within the set, the explained discrepancy v(S) = D(ideal twin) - D(twin with S) is shared by Shapley values
(Shapley 1953), computed exactly over every subset of the set (at most 2^:data:`MAX_SET` twins, cached), and
each pair's interaction is v({i, j}) - v({i}) - v({j}) (Grabisch & Roubens 1999, pairwise index at the empty
coalition): negative when the two explain the same statistics, positive when each needs the other.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from smokenav.datasets.sim.gridworld import GridWorld
from smokenav.datasets.sim.world import World

from smokenav.core.log import Log
from smokenav.core.trajectory import Trajectory2D

from .where import Restate, Where, where
from .which import Candidate, Ranked, discrepancy, remaining

MIN_GAIN = 3.0
MAX_SET = 4


@dataclass(frozen=True, slots=True)
class EffectSet:
    members: tuple[Candidate, ...]
    discrepancy_before: float  # the ideal twin's
    discrepancy_after: float  # the twin carrying every member
    shapley: tuple[float, ...]  # per member: its share of the discrepancy removed (sums to before - after)
    interactions: tuple[tuple[str, str, float], ...]  # per pair: v(ij) - v(i) - v(j)
    steps: tuple[tuple[str, str, float], ...]  # ("add" | "drop", effect, discrepancy after the step)

    @property
    def share(self) -> float:
        b = self.discrepancy_before
        return (b - self.discrepancy_after) / b if b > 0 else 0.0

    @property
    def specs(self) -> tuple[str, ...]:
        return tuple(c.spec for c in self.members)

    def as_dict(self) -> dict[str, object]:
        b = self.discrepancy_before
        return {"effects": [c.spec for c in self.members], "share": self.share,
                "discrepancy_before": b, "discrepancy_after": self.discrepancy_after,
                "shapley": {c.name: v for c, v in zip(self.members, self.shapley, strict=True)},
                "shapley_share": {c.name: (v / b if b > 0 else 0.0)
                                  for c, v in zip(self.members, self.shapley, strict=True)},
                "interactions": [{"a": a, "b": bb, "value": v} for a, bb, v in self.interactions],
                "steps": [{"step": s, "effect": e, "discrepancy": d} for s, e, d in self.steps]}


def select(log: Log, world: World | GridWorld, path: Trajectory2D, w: Where, ranked: Sequence[Ranked],
           seed: int = 0, progress: Callable[[str], None] | None = None, restate: Restate | None = None
           ) -> EffectSet:
    """Select a set of the ``ranked`` candidates and share the discrepancy among its members (each set's twin
    measured as the log was: ``restate``, as in :func:`~.which.rank`)."""
    from smokenav.datasets.sim.simulate import to_log

    from .twin import build_twin

    say = progress or (lambda _s: None)
    before = discrepancy(w.statistics)
    # every candidate may join: one that explains nothing alone (its twin disturbs what a larger effect already
    # disturbs) can still explain its own statistics once that effect is in
    pool = [r.candidate for r in ranked]
    by_name = {c.name: c for c in pool}
    left: dict[frozenset[str], float] = {frozenset(): before}
    for r in ranked:
        left[frozenset({r.candidate.name})] = r.discrepancy_after

    def d(names: frozenset[str]) -> float:
        if names not in left:
            say(f"twin with {' + '.join(sorted(names))}")
            effects = tuple(by_name[n].effect() for n in sorted(names))
            twin, _ = build_twin(log, world, path, effects, seed=seed + 1)
            w2 = where(to_log(twin), world, path, seed=seed, calibrate=False)
            if restate is not None:
                w2 = restate(twin, w2)
            left[names] = remaining(w.statistics, w2.statistics, any(e.changes_scan_clock() for e in effects))
        return left[names]

    steps: list[tuple[str, str, float]] = []
    chosen: frozenset[str] = frozenset()
    if pool and ranked[0].share > 0:
        chosen = frozenset({pool[0].name})
        steps.append(("add", pool[0].name, d(chosen)))
    while len(chosen) < min(MAX_SET, len(pool)):
        trials = {n: d(chosen | {n}) for n in by_name if n not in chosen}
        best = min(trials, key=lambda n: trials[n])
        if d(chosen) - trials[best] < MIN_GAIN:
            break
        chosen = chosen | {best}
        steps.append(("add", best, trials[best]))
    dropped = True
    while dropped and len(chosen) > 1:
        dropped = False
        for n in sorted(chosen, key=lambda n: d(chosen - {n})):
            if d(chosen - {n}) - d(chosen) < MIN_GAIN:
                chosen = chosen - {n}
                steps.append(("drop", n, d(chosen)))
                dropped = True
                break
    members = [n for n in (c.name for c in pool) if n in chosen]
    phi, inter = shapley(members, lambda s: before - d(s))
    return EffectSet(tuple(by_name[n] for n in members), before, d(frozenset(members)) if members else before,
                     phi, inter, tuple(steps))


def shapley(members: Sequence[str], v: Callable[[frozenset[str]], float]
            ) -> tuple[tuple[float, ...], tuple[tuple[str, str, float], ...]]:
    """Exact Shapley values of the game ``v`` (v(empty set) = 0) over ``members``, and each pair's interaction
    v({a, b}) - v({a}) - v({b})."""
    k = len(members)
    phi = []
    for i in members:
        others = [m for m in members if m != i]
        total = 0.0
        for size in range(k):
            weight = math.factorial(size) * math.factorial(k - size - 1) / math.factorial(k)
            for t in itertools.combinations(others, size):
                total += weight * (v(frozenset((*t, i))) - v(frozenset(t)))
        phi.append(total)
    inter = tuple((a, b, v(frozenset((a, b))) - v(frozenset((a,))) - v(frozenset((b,))))
                  for a, b in itertools.combinations(members, 2))
    return tuple(phi), inter
