"""Hector's witness (:mod:`.evidence`): the odometry's own pose, tested on gmapping's likelihood field.

At every frame the witness's pose moves by the odometry increment. At those of hector's map updates that
fall on gmapping's schedule the scan is judged at that pose by
:class:`~.gridwitness.LikelihoodWitness` (a map of the odometry's recent scans, where a match must gain
significantly over the odometric pose). Until the evidence is first judged the witness also keeps a hector
pyramid of the whole path, built at its poses, and its pose at every key, for hector to take if the odometry
is trusted then. Kept for the first trust whenever it came, it ruined a log whose mild wheel noise looked
perfect for a long stretch (README, "Perfect wheels in hector").
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from smokenav.core.geometry import Pose2D

from .beams import Beams
from .evidence import EvidenceRule, MatchEvidence
from .gridwitness import LikelihoodWitness
from .kernels import MapPyramid, UpdateModel
from .tilemaps import TileBeams


class PyramidWitness:
    """The odometry's own pose and maps beside hector's estimate; it never reads the estimate."""

    def __init__(self, rule: EvidenceRule, mount: Pose2D, resolution: float, levels: int, model: UpdateModel
                 ) -> None:
        self.test = LikelihoodWitness(rule, mount.as_array())
        self.resolution = resolution
        self.levels = levels
        self.model = model
        self.pose = Pose2D()
        self.whole: MapPyramid | None = None  # the whole path's, until the first judgement
        self.path: list[tuple[float, float, float]] = []  # the pose at each of hector's keys, until then
        self.adopted = False

    @property
    def evidence(self) -> MatchEvidence:
        return self.test.evidence

    def start(self, pose: Pose2D) -> None:
        """The first scan's pose, where hector's map starts."""
        self.pose = pose
        self.whole = MapPyramid(self.resolution, self.levels, (pose.x, pose.y))

    def move(self, increment: Pose2D) -> None:
        self.pose = self.pose.compose(increment)
        self.test.move(increment)

    @property
    def due(self) -> bool:
        """Whether this map update is one of the test's (:attr:`~.gridwitness.LikelihoodWitness.due`)."""
        return self.test.due

    def key(self) -> None:
        """Hector keyed this frame: remember the witness's pose there while the whole path is kept."""
        if self.whole is not None:
            p = self.pose
            self.path.append((p.x, p.y, p.theta))

    def judge(self, b: TileBeams) -> bool:
        """At one of hector's map updates that is :attr:`due`, before its scan is added: whether the odometry is
        trusted."""
        return self.test.judge(b, self.pose.as_array())

    def integrate(self, b: Beams, tb: TileBeams | None) -> None:
        """At each of hector's map updates: the scan into the whole path's pyramid at the witness's pose, until the
        evidence has first been judged; and, with ``tb`` (an update of the test's), into the test's maps."""
        if self.whole is not None and not self.evidence.warming_up:
            self.whole, self.path = None, []
        if tb is not None:
            self.test.integrate(tb, self.pose.as_array())
        if self.whole is not None:
            sensor_xy, ends, hit = b.in_map(self.pose)
            self.whole.integrate(sensor_xy, ends, hit, self.model, b.weights())

    def adopt(self) -> tuple[MapPyramid, NDArray[np.float64]]:
        """The whole path's pyramid and the poses at hector's keys so far, for hector to take at the first
        judgement; the witness keeps neither after."""
        assert self.whole is not None and not self.adopted
        whole, path = self.whole, np.array(self.path).reshape(-1, 3)
        self.whole, self.path, self.adopted = None, [], True
        return whole, path
