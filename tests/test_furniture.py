"""The moved-furniture effect and its diagnosis: only free-standing furniture moves, by the given distance,
clear of walls and of the route; "which" finds the pieces gone, where they went, and a twin carrying the
fitted moves reproduces the log."""

from __future__ import annotations

import math

import numpy as np
import pytest
from smokenav.core.errors import UsageError
from smokenav.datasets.sim.effects import describe_catalogue, parse_effect
from smokenav.datasets.sim.furniture import ROUTE_CLEARANCE_M, SURFACE_CLEARANCE_M, move_furniture, pieces
from smokenav.datasets.sim.robot import DriveParams
from smokenav.datasets.sim.sensors import LASER_MODELS, RobotSensors
from smokenav.datasets.sim.simulate import simulate_trial, to_log
from smokenav.datasets.sim.world import World, WorldBuilder
from smokenav.datasets.sim.worlds import scenario


def _room() -> World:
    b = WorldBuilder("room")
    b.room(0.0, 0.0, 8.0, 6.0)
    b.box(2.0, 4.5, 0.8, 0.5, "wood")
    b.box(6.0, 1.5, 0.6, 0.6, "cardboard", yaw=0.3)
    b.box(4.0, 3.0, 0.4, 0.4, "wall")  # a pillar: structure, not furniture
    b.box(6.5, 4.5, 2.5, 1.2, "wood")  # too large to count as furniture
    return b.build()


def test_only_free_standing_furniture_counts_and_it_moves_as_told() -> None:
    w = _room()
    found = pieces(w, 1.5)
    centres = sorted(tuple(np.round(w.segments[i].reshape(-1, 2).mean(0), 6)) for i in found)
    assert centres == [(2.0, 4.5), (6.0, 1.5)]
    route = np.column_stack((np.linspace(1.0, 7.0, 200), np.full(200, 3.0)))
    moved, which = move_furniture(w, route, 5, 0.9, 0.4, 1.5, np.random.default_rng(3))
    assert len(which) == 2, "both pieces are in view and have room"
    again = move_furniture(w, route, 5, 0.9, 0.4, 1.5, np.random.default_rng(3))[0]
    assert np.array_equal(moved.segments, again.segments)
    changed = np.nonzero(np.any(moved.segments != w.segments, axis=1))[0]
    assert sorted(set(changed)) == sorted(int(i) for idx in found for i in idx)
    for idx in found:
        before, after = w.segments[idx].reshape(-1, 2), moved.segments[idx].reshape(-1, 2)
        assert math.hypot(*(after.mean(0) - before.mean(0))) == pytest.approx(0.9, abs=1e-9)
        # the same outline (a rigid move), turned by at most 0.4 rad
        assert np.allclose(np.linalg.norm(np.diff(after, axis=0), axis=1), np.linalg.norm(np.diff(before, axis=0), axis=1))
        e0, e1 = before[1] - before[0], after[1] - after[0]
        assert abs(math.remainder(math.atan2(e1[1], e1[0]) - math.atan2(e0[1], e0[0]), 2 * math.pi)) <= 0.4 + 1e-9
        keep = np.ones(w.segments.shape[0], dtype=bool)
        keep[idx] = False
        rest = World("rest", moved.segments[keep], moved.material_index[keep], moved.materials, moved.bounds)
        assert rest.clearance(after).min() >= SURFACE_CLEARANCE_M
        piece = World("piece", moved.segments[idx], moved.material_index[idx], moved.materials, moved.bounds)
        assert piece.clearance(route).min() >= ROUTE_CLEARANCE_M
    with pytest.raises(UsageError):
        parse_effect("moved-furniture:shift=-1")
    with pytest.raises(UsageError):
        parse_effect("moved-furniture:moves=1")  # set by the diagnosis, not by a spec
    assert "moves = " not in describe_catalogue()


def test_which_finds_the_pieces_moved_and_a_twin_with_the_fitted_moves_reproduces_the_log() -> None:
    from dataclasses import replace

    from smokenav.datasets.sim.simulate import _rng
    from smokenav.diagnose.twin import build_twin
    from smokenav.diagnose.where import where
    from smokenav.diagnose.which import candidates

    name, spec, seed = "gen-clutter-7", "moved-furniture:n=3,shift=1.5,turn=0.4", 1
    world = scenario(name).world
    sensors = replace(RobotSensors(sonar=None), laser=LASER_MODELS["360"])
    sim = simulate_trial(name, "tour", [spec], seed=seed, sensors=sensors, drive_params=DriveParams(max_duration_s=60.0))
    log = to_log(sim)
    eff = parse_effect(spec)
    truth, which = move_furniture(world, sim.gt_poses[:, :2], eff.n, eff.shift, eff.turn, eff.max_size,
                                  _rng(seed, eff.NAME))
    assert len(which) == 3
    w = where(log, world, sim.truth)
    got = {c.name: c for c in candidates(w, None, world)}
    c = got["moved-furniture"]
    assert c.params["n"] == 3 and c.params["shift"] == pytest.approx(1.5, abs=0.05)
    of = {int(idx[0]): idx for idx in pieces(world, 2.0)}
    true_moves = {tuple(np.round(world.segments[of[i]].reshape(-1, 2).mean(0), 3)):
                  truth.segments[of[i]].reshape(-1, 2).mean(0) - world.segments[of[i]].reshape(-1, 2).mean(0)
                  for i in which}
    assert len(c.moves) == 3
    for x, y, dx, dy, _ in c.moves:
        want = true_moves[tuple(np.round((x, y), 3))]
        assert math.hypot(dx - want[0], dy - want[1]) < 0.05
    # the twin with the fitted moves leaves next to nothing of the log's environment differences
    twin, _ = build_twin(log, world, sim.truth, (c.effect(),), seed=1)
    after = {s.name: s for s in where(to_log(twin), world, sim.truth).statistics}
    before = {s.name: s for s in w.statistics}
    for k in ("missing surfaces", "unexpected obstacles"):
        assert before[k].significant
        assert abs(after[k].difference - before[k].difference) < 0.1 * before[k].difference
    # without furniture to move the effect changes nothing, and a map has none
    clean = simulate_trial("gen-corridor-1", "tour", [], seed=0, sensors=sensors, drive_params=DriveParams(max_duration_s=20.0))
    moved = simulate_trial("gen-corridor-1", "tour", ["moved-furniture"], seed=0, sensors=sensors,
                           drive_params=DriveParams(max_duration_s=20.0))
    assert all(np.array_equal(a.ranges, b.ranges) for a, b in zip(clean.scans, moved.scans, strict=True))
