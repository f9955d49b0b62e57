"""Whether a scan match can still beat the odometry: the rule a witness's evidence is judged by.

A mapper with odometry keeps a *witness* beside its estimate: maps built from the odometry alone, on which
each update's scan is laid at the odometric pose and matched from there. The match's gain over the odometric
pose, as a paired significance over the beams (Vuong, "Likelihood ratio tests for model selection and
non-nested hypotheses", Econometrica 1989; its standard error from batch means, Schmeiser 1982), is the
update's *z*. With perfect wheels a match only fits the scan's noise and *z* stays small; with wheels that
err, the scan disagrees with the odometry's own recent map and the match gains. :class:`MatchEvidence`
averages the z and says when the odometry is to be trusted; :class:`RecentMaps` keeps the witness's map to
the odometry's recent scans, where wheel noise has not yet smeared it into double walls. The witness never
reads the estimate, so what the mapper took cannot vouch for itself. Used by gmapping and hector.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class EvidenceRule:
    """How the updates' z are judged.

    ``threshold``: trust the odometry where the averaged z is below it (0: never). ``memory``: the updates
    the exponential average spans (their plain mean until that many are seen). ``warmup``: the update the
    evidence is first judged at. ``cap``: each z is capped here, so that one large gain does not stand for
    ``memory`` updates. ``window``: the updates after which the older of the witness's two recent maps starts
    again, so that it holds the last ``window`` + 1 to ``2 * window`` updates' scans."""

    threshold: float
    memory: int = 10
    warmup: int = 10
    cap: float = 10.0
    window: int = 10

    def __post_init__(self) -> None:
        if self.threshold < 0.0 or self.memory < 1 or self.warmup < 1 or self.cap <= 0.0 or self.window < 1:
            raise ValueError(f"an evidence rule needs threshold >= 0 and positive memory, warm-up, cap and window: "
                             f"{self}")


class MatchEvidence:
    """The matches' averaged significance over the odometry, recent and over the whole run.

    The odometry is trusted from the rule's warm-up on where both the exponential average of the capped z
    and their mean over the whole run are under the threshold: wheels are the robot's and do not turn
    perfect, so a stretch where the scan sees too little to tell them from right (ACES: 11 of 430 of
    gmapping's updates) does not trust wheels it has seen err."""

    def __init__(self, rule: EvidenceRule) -> None:
        self.rule = rule
        self.value: float | None = None  # the exponential average
        self.updates = 0
        self.total = 0.0  # the capped z of every update so far
        self.trusted_updates = 0

    def judge(self, z: float) -> bool:
        """Add one update's z; whether the odometry is trusted at this update."""
        r = self.rule
        z = min(z, r.cap)
        self.updates += 1
        self.total += z
        a = 1.0 / min(self.updates, r.memory)
        self.value = z if self.value is None else (1.0 - a) * self.value + a * z
        trusted = (self.updates >= r.warmup and self.value < r.threshold
                   and self.total < r.threshold * self.updates)
        self.trusted_updates += trusted
        return trusted

    @property
    def first_judgement(self) -> bool:
        """Whether the last update judged was the rule's warm-up, the first one it can trust at."""
        return self.updates == self.rule.warmup

    @property
    def warming_up(self) -> bool:
        """Whether the evidence is yet to be judged (a witness's whole path is still wanted)."""
        return self.updates < self.rule.warmup

    @property
    def run_mean(self) -> float:
        return self.total / max(self.updates, 1)


class RecentMaps:
    """Which of a witness's two recent maps to match on, and when one starts again.

    Map ``older`` was last reset first, so it holds the most scans; every ``window`` updates it is reset
    and becomes the newer one."""

    def __init__(self, window: int) -> None:
        self.window = window
        self.since = [0, 0]  # the update each map was last reset at

    @property
    def older(self) -> int:
        return 0 if self.since[0] <= self.since[1] else 1

    def due(self, update: int) -> int | None:
        """At update ``update`` (counted from 0, before the scan is added): the map to reset, if one is due."""
        if update % self.window != 0:
            return None
        k = self.older
        self.since[k] = update
        return k
