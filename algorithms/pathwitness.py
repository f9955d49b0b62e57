"""A mapper's witness (:mod:`.evidence`): the odometry's own pose, tested on gmapping's likelihood field, and
the map and path a mapper takes from it.

At every frame the witness's pose moves by the odometry increment. At those of the mapper's map updates that
fall on gmapping's schedule the scan is judged at that pose by :class:`~.gridwitness.LikelihoodWitness` (a
map of the odometry's recent scans, where a match must gain significantly over the odometric pose). Until the
evidence is first judged the witness also keeps a map of the mapper's own kind built along its path, and its
pose at every key, for the mapper to take if the odometry is trusted then. Kept for the first trust whenever
it came, it ruined a log whose mild wheel noise looked perfect for a long stretch (README, "Perfect wheels in
hector").
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from smokenav.core.geometry import Pose2D

from .beams import Beams
from .evidence import EvidenceRule, MatchEvidence
from .gridwitness import LikelihoodWitness
from .poses import OdometryDelta
from .tilemaps import TileBeams

M = TypeVar("M")


class PathWitness(Generic[M]):
    """The odometry's own pose and maps beside a mapper's estimate; it never reads the estimate. ``new_map``
    starts a map of the mapper's kind at a pose, ``draw`` adds a scan to it at a pose."""

    def __init__(self, rule: EvidenceRule, mount: Pose2D, new_map: Callable[[Pose2D], M],
                 draw: Callable[[M, Beams, Pose2D], None]) -> None:
        self.test = LikelihoodWitness(rule, mount.as_array())
        self.odometry = OdometryDelta()
        self.new_map = new_map
        self.draw = draw
        self.pose = Pose2D()
        self.whole: M | None = None  # the whole path's, until the first judgement
        self.path: list[tuple[float, float, float]] = []  # the pose at each of the mapper's keys, until then
        self.adopted = False

    @property
    def evidence(self) -> MatchEvidence:
        return self.test.evidence

    def start(self, pose: Pose2D) -> None:
        """The first scan's pose, where the mapper's map starts."""
        self.pose = pose
        self.whole = self.new_map(pose)

    def move(self, odometry: Pose2D | None) -> None:
        """A frame's odometry reading (None: none): the witness's pose moves by the increment since the last."""
        increment = self.odometry.step(odometry)[0]
        self.pose = self.pose.compose(increment)
        self.test.move(increment)

    @property
    def due(self) -> bool:
        """Whether this map update is one of the test's (:attr:`~.gridwitness.LikelihoodWitness.due`)."""
        return self.test.due

    def key(self) -> None:
        """The mapper keyed this frame: remember the witness's pose there while the whole path is kept."""
        if self.whole is not None:
            p = self.pose
            self.path.append((p.x, p.y, p.theta))

    def judge(self, b: TileBeams) -> bool:
        """At one of the mapper's map updates that is :attr:`due`, before its scan is added: whether the
        odometry is trusted."""
        return self.test.judge(b, self.pose.as_array())

    def integrate(self, b: Beams, tb: TileBeams | None) -> None:
        """At each of the mapper's map updates: the scan into the whole path's map at the witness's pose, until
        the evidence has first been judged; and, with ``tb`` (an update of the test's), into the test's maps."""
        if self.whole is not None and not self.evidence.warming_up:
            self.whole, self.path = None, []
        if tb is not None:
            self.test.integrate(tb, self.pose.as_array())
        if self.whole is not None:
            self.draw(self.whole, b, self.pose)

    def adopt(self) -> tuple[M, NDArray[np.float64]]:
        """The whole path's map and the poses at the mapper's keys so far, for the mapper to take at the first
        judgement; the witness keeps neither after."""
        assert self.whole is not None and not self.adopted
        whole, path = self.whole, np.array(self.path).reshape(-1, 3)
        self.whole, self.path, self.adopted = None, [], True
        return whole, path

    def summary(self) -> dict[str, Any]:
        """The witness in a mapper's ``run.json`` (nothing before the first judgement): the evidence's last
        10-update average and its whole-run mean, the updates judged and those on the odometry, and whether the
        mapper took the witness's path and map."""
        e = self.evidence
        if e.value is None:
            return {}
        return {"match_evidence": e.value, "match_evidence_run": e.run_mean, "odometric_updates": e.trusted_updates,
                "witness_adopted": self.adopted, "evidence_updates": e.updates}
