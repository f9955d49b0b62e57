"""Environment: where the log sees what the map lacks, or misses what the map has.

A beam whose residual against the twin is beyond :data:`~.laser.GATE_M` is not laser error: a log range
much shorter than the twin's is something in front of the mapped surface (a person, a door left open on
the map and closed now, smoke), one much longer is a mapped surface the beam went through or past (glass,
a moved object, a door). Beams at the twin's depth edges are left out (a mixed pixel or an edge a cell
away is not the environment). The heat map counts each kind per map cell, as a fraction of the beams the
twin aimed at that cell.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .compare import Statistic, measure
from .laser import EDGE_JUMP_M, GATE_M
from .pairing import Pair

HEAT_CELL_M = 0.25
HOT_P = 1e-4  # per-cell tail probability of a hotspot (thousands of cells are tested)


@dataclass(frozen=True, eq=False)
class Heatmap:
    """Per cell (row 0 at ``origin``'s y), the fraction of the returns there (the twin's, plus the log's
    unexpected ones) that disagreed."""

    origin: tuple[float, float]
    cell_m: float
    unexpected: NDArray[np.float32]  # the log saw something in front of the map's surface
    missing: NDArray[np.float32]  # the log saw through or past the map's surface
    aimed: NDArray[np.int32]

    def hotspots(self, count: int = 5, min_beams: int = 20) -> list[dict[str, float]]:
        """The cells with the largest disagreement, most first."""
        tot = np.where(self.aimed >= min_beams, self.unexpected + self.missing, 0.0)
        order = np.argsort(tot, axis=None)[::-1][:count]
        out = []
        for flat in order:
            r, c = np.unravel_index(flat, tot.shape)
            if tot[r, c] <= 0:
                break
            out.append({"x": self.origin[0] + (c + 0.5) * self.cell_m, "y": self.origin[1] + (r + 0.5) * self.cell_m,
                        "unexpected": float(self.unexpected[r, c]), "missing": float(self.missing[r, c]),
                        "beams": int(self.aimed[r, c])})
        return out


def _not_edge(p: Pair) -> NDArray[np.bool_]:
    """Beams away from the twin's depth edges and from where its hits meet misses."""
    _, boundary = p.depth_edges(EDGE_JUMP_M)
    near = np.zeros(p.twin.shape, dtype=bool)
    near[:, :-1] |= boundary
    near[:, 1:] |= boundary
    return ~near


def _twin_cells(p: Pair) -> NDArray[np.int64]:
    """Per beam, the heat-map cell where the twin's beam ended (-1: no hit)."""
    a = p.laser_poses[:, 2:3] + p.angles[None, :]
    hit = p.twin_hit()
    tr = np.where(hit, p.twin, 0.0)
    x = p.laser_poses[:, 0:1] + tr * np.cos(a)
    y = p.laser_poses[:, 1:2] + tr * np.sin(a)
    key = (np.floor(x / HEAT_CELL_M).astype(np.int64) * 1_000_003 + np.floor(y / HEAT_CELL_M).astype(np.int64))
    return np.where(hit, key, -1)


def phantom_beams(p: Pair) -> NDArray[np.bool_]:
    """The log reads a surface where the twin's beam meets nothing in range (away from depth edges)."""
    with np.errstate(invalid="ignore"):
        real_hit = np.isfinite(p.real) & (p.real < p.range_max) & (p.real >= p.range_min)
    tmiss = ~p.twin_hit() & ~np.isnan(p.twin)
    return real_hit & tmiss & _not_edge(p)


def hot_beams(p: Pair) -> NDArray[np.bool_]:
    """Beams in environment episodes: scans, or map cells, with more residuals beyond the gate than the twin's
    fidelity allows.

    The laser itself never reads a range far in front of or behind the surface (noise stays inside the gate,
    mixed pixels sit at depth edges, which are left out); things the map lacks do. So a scan (smoke around
    the robot, people beside it) or a map cell where the twin's beam ended (glass, a moved object) whose
    count of such residuals exceeds ``fidelity.rate`` times its beams with Poisson tail probability below
    :data:`HOT_P` is a hotspot, and every beam of it, dropouts included, is the environment's, not the
    laser's."""
    from scipy.stats import poisson

    phantom = phantom_beams(p)
    use = (p.usable() & _not_edge(p) & p.resolvable(GATE_M)) | phantom
    with np.errstate(invalid="ignore"):
        far = phantom | (use & (np.abs(p.real.astype(np.float64) - p.twin) > GATE_M))
    floor = p.fidelity.rate

    def hot(observed: NDArray[np.float64], beams: NDArray[np.float64]) -> NDArray[np.bool_]:
        expect = np.maximum(floor * beams, 1e-9)
        return (observed >= 5) & (poisson.sf(observed - 1, expect) < HOT_P)

    hot_scan = hot(far.sum(1).astype(float), use.sum(1).astype(float))
    cells = _twin_cells(p)
    m = use & (cells >= 0)
    uniq, idx = np.unique(cells[m], return_inverse=True)
    hot_cell = hot(np.bincount(idx, weights=far[m].astype(float), minlength=uniq.size),
                   np.bincount(idx, minlength=uniq.size).astype(float))
    out = np.zeros(p.real.shape, dtype=bool)
    out |= hot_scan[:, None]
    hc = np.zeros(p.real.shape, dtype=bool)
    hc[m] = hot_cell[idx]
    # a hot cell's dropouts too (beams into glass with nothing behind it)
    th = p.twin_hit() & (cells >= 0)
    pos = np.searchsorted(uniq, cells[th])
    pos = np.clip(pos, 0, max(uniq.size - 1, 0))
    hc[th] = (uniq.size > 0) & (uniq[pos] == cells[th]) & hot_cell[pos] if uniq.size else False
    return out | hc


def environment_statistics(p: Pair, seed: int, hot: NDArray[np.bool_] | None = None
                           ) -> tuple[list[Statistic], Heatmap]:
    phantom = phantom_beams(p)
    usable = (p.usable() & _not_edge(p) & p.resolvable(GATE_M)) | phantom
    with np.errstate(invalid="ignore"):
        e = np.where(phantom, -np.inf, p.real.astype(np.float64) - p.twin)
    short = usable & (e < -GATE_M)
    long_ = usable & (e > GATE_M)
    if hot is not None:  # beams swallowed at a hotspot: the beam went into something the map lacks
        lost = hot & p.twin_hit() & ~np.isfinite(p.real)
        long_ = long_ | lost
        usable = usable | lost
    n_use = usable.sum(1).astype(float)
    s_cnt, l_cnt = short.sum(1).astype(float), long_.sum(1).astype(float)
    out = [
        measure("environment", "unexpected obstacles", "1", p.scans,
                lambda i: (float(s_cnt[i].sum() / max(n_use[i].sum(), 1.0)), 0.0), p.fidelity.rate, seed),
        measure("environment", "missing surfaces", "1", p.scans,
                lambda i: (float(l_cnt[i].sum() / max(n_use[i].sum(), 1.0)), 0.0), p.fidelity.rate, seed),
    ]
    # heat map: unexpected obstacles where the log's beam ended, missing surfaces where the twin's did
    a = p.laser_poses[:, 2:3] + p.angles[None, :]
    ca, sa = np.cos(a), np.sin(a)
    tr = np.where(usable, np.where(np.isfinite(p.twin), p.twin, np.nan), np.nan)
    rr = np.where(short, p.real, np.nan)
    tx, ty = p.laser_poses[:, 0:1] + tr * ca, p.laser_poses[:, 1:2] + tr * sa
    rx, ry = p.laser_poses[:, 0:1] + rr * ca, p.laser_poses[:, 1:2] + rr * sa
    ok_t = np.isfinite(tx)
    ok_r = np.isfinite(rx)
    if ok_t.any():
        xs = np.concatenate((tx[ok_t], rx[ok_r]))
        ys = np.concatenate((ty[ok_t], ry[ok_r]))
        x0, y0 = float(np.floor(xs.min())), float(np.floor(ys.min()))
        w = int(np.ceil((xs.max() - x0) / HEAT_CELL_M)) + 1
        h = int(np.ceil((ys.max() - y0) / HEAT_CELL_M)) + 1

        def cells(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.int64]:
            return ((y - y0) / HEAT_CELL_M).astype(np.int64) * w + ((x - x0) / HEAT_CELL_M).astype(np.int64)

        ft, fr = cells(tx[ok_t], ty[ok_t]), cells(rx[ok_r], ry[ok_r])
        aimed = np.bincount(ft, minlength=h * w) + np.bincount(fr, minlength=h * w)
        mi = np.bincount(ft, weights=long_[ok_t].astype(float), minlength=h * w)
        un = np.bincount(fr, minlength=h * w).astype(float)
        den = np.maximum(aimed, 1)
        heat = Heatmap((x0, y0), HEAT_CELL_M, (un / den).reshape(h, w).astype(np.float32),
                       (mi / den).reshape(h, w).astype(np.float32), aimed.reshape(h, w).astype(np.int32))
    else:
        z = np.zeros((1, 1), dtype=np.float32)
        heat = Heatmap((0.0, 0.0), HEAT_CELL_M, z, z, z.astype(np.int32))
    return out, heat
