"""Grid kernels shared by every mapper (numba; each is tested against a slow reference).

* :mod:`.raytrace`: log-odds occupancy update by ray traversal;
* :mod:`.lookup`: bilinear map lookup with gradient, Gauss-Newton scan-to-map alignment;
* :mod:`.fields`: distance map and likelihood field;
* :mod:`.normals`: neighbourhood moments and line normals of scan points, for the scan's degeneracy;
* :mod:`.gridmap`: a log-odds grid that grows as the robot explores, and a multi-resolution pyramid.
"""

from pathlib import Path

from .fields import distance_map, likelihood_field
from .gridmap import GridMap, GrowingGrid, MapPyramid, UpdateModel
from .lookup import bilinear_prob, gauss_newton_match, gauss_newton_pyramid
from .raytrace import line_cells, update_rays

__all__ = [
    "GridMap",
    "GrowingGrid",
    "MapPyramid",
    "UpdateModel",
    "bilinear_prob",
    "distance_map",
    "gauss_newton_match",
    "gauss_newton_pyramid",
    "likelihood_field",
    "line_cells",
    "update_rays",
]


def cache_is_warm() -> bool:
    """Whether numba's on-disk cache holds every kernel module here as its source now reads (else the next
    :func:`warmup` compiles, which takes tens of seconds)."""
    import re

    here = Path(__file__).parent
    cache = here / "__pycache__"
    for src in here.glob("*.py"):
        if not re.search(r"^@njit", src.read_text(errors="replace"), flags=re.M):
            continue
        index = list(cache.glob(f"{src.stem}.*.nbi")) if cache.is_dir() else []
        if not any(_index_is_current(f, src) for f in index):
            return False
    return True


def _index_is_current(index: Path, src: Path) -> bool:
    """Whether a numba cache index was written by this numba for the source as it now reads: numba stamps an
    index with the SHA-256 of the source file's content (a checkout or ``touch`` that keeps it does not make it
    stale); an index that cannot be read counts as current when it is newer than the source."""
    import hashlib
    import pickle

    import numba

    try:
        with index.open("rb") as f:
            if pickle.load(f) != numba.__version__:
                return False
            stamp = pickle.loads(f.read())[0]
        return bool(stamp == hashlib.sha256(src.read_bytes()).digest())
    except Exception:  # another numba's layout: fall back on the files' times
        return index.stat().st_mtime >= src.stat().st_mtime


def warmup() -> None:
    """Compile (or load from numba's cache) every kernel on tiny inputs, so no run times a compile."""
    import numpy as np

    from .holes import draw_rays, pattern_search, rmhc_search, scan_score
    from .coverage import seen_points
    from .normals import line_normals, median, neighbourhood_moments, turn_levers
    from .surfaces import join_surfaces

    neighbourhood_moments(np.zeros(3), np.ones(3), np.ones(3), 1)
    line_normals(np.linspace(1.0, 2.0, 8), np.ones(8), 2, 0.2, 5.0, 5, 0.2)
    median(np.ones(3))
    turn_levers(np.ones((3, 2)), np.ones((2, 2)), np.array([0, 2], dtype=np.int64))
    arc = np.column_stack((np.cos(np.linspace(0.1, 1.0, 6)), np.sin(np.linspace(0.1, 1.0, 6))))
    join_surfaces(arc, 0.0, 0.0, 0.3, 0.5, 0.03, 0.015, 0.0)
    seen_points(arc * 0.5, np.zeros((1, 3)), np.linspace(0.1, 1.0, 6), np.ones(6), np.array([0, 6], dtype=np.int64),
                np.array([0.3]), 0.2)
    lo = np.zeros((8, 8), dtype=np.float32)
    prob = np.full((8, 8), 0.5, dtype=np.float32)
    mark = np.zeros((8, 8), dtype=np.int32)
    ends = np.array([[0.3, 0.2], [0.1, 0.35]])
    hit = np.array([True, False])
    update_rays(lo, prob, mark, 1, 0.0, 0.0, 0.05, 0.01, 0.01, ends, hit, -0.4, 0.9, -50.0, 50.0, np.ones(0, np.float32))
    update_rays(lo, prob, mark, 2, 0.0, 0.0, 0.05, 0.01, 0.01, ends, hit, -0.4, 0.9, -50.0, 50.0,
                np.ones(ends.shape[0], np.float32))
    bilinear_prob(prob, 0.0, 0.0, 0.05, ends)
    from .gridmap import _supported

    _supported(prob, 0.0, 0.0, 0.05, 0.0, 0.0, 1.0, 0.0, ends)
    gauss_newton_match(prob, 0.0, 0.0, 0.05, ends, np.ones(0), np.zeros(3), 1, 0.2, True)
    for n in (1, 2, 3):  # the pyramids of 1-3 levels
        gauss_newton_pyramid((prob,) * n, np.zeros((n, 2)), np.full(n, 0.05), ends, np.ones(0), 0.0, 0.0, 0.0, 1, 1, 0.2,
                             False)
    line_cells(0, 0, 3, 5)
    m = np.full((8, 8), 32750, dtype=np.uint16)
    seen = np.zeros((8, 8), dtype=np.bool_)
    draw_rays(m, seen, 0.0, 0.0, 0.05, 0.01, 0.01, ends, hit, 0.1, 50)
    scan_score(m, 0.0, 0.0, 0.05, ends, np.zeros(3))
    rmhc_search(m, 0.0, 0.0, 0.05, ends, np.zeros(3), 0.01, 0.01, 3, np.uint64(1))
    pattern_search(m, 0.0, 0.0, 0.05, ends, np.zeros(3), 0.01, 0.01, 10)
    from smokenav.algorithms.beams import _project

    _project(np.array([1.0, np.inf, np.nan], dtype=np.float32), np.ones((3, 2)), 0.0, 0.0, 0.1, 10.0, 2.0,
             np.empty(3, np.int64))
    from .correlative import (correlate, correlate_pruned, fill_grid, smear_kernel, valid_points, valid_points_many,
                              window_max)

    kern = smear_kernel(0.01, 0.03)
    cg = np.zeros((40, 40), dtype=np.uint8)
    fill_grid(cg, 0.0, 0.0, 0.01, ends, kern)
    valid_points(ends, 0.0, 0.0)
    valid_points_many(ends, np.array([0, 2]), 0.0, 0.0)
    correlate(cg, 0.0, 0.0, 0.01, ends, 0.1, 0.1, 0.0, 1, 1, np.zeros(1), True, 0.09, 0.12, 0.5, 0.9)
    correlate_pruned(cg, window_max(cg, 3), 2, 0.0, 0.0, 0.01, ends, 0.1, 0.1, 0.0, 2, 1, np.zeros(1), 0.1)
    from .gmatch import beam_likelihoods, likelihood_and_score, match_particles, optimize, proposal
    from .significance import gain_z
    from .sharedgrid import TilePool, occupancy_image, register_scan

    pool = TilePool(8)
    table = np.full((2, 2), -1, np.int32)
    register_scan(table, pool.vh, pool.sxy, pool.ref, pool.free, pool.top, 0.0, 0.0, 0.05,
                  0.01, 0.01, ends, hit, np.full(ends.shape[0], 1024, np.int32))
    occupancy_image(table, pool.vh)
    rr = np.array([0.3, 0.2])
    aa = np.array([0.0, 1.0])
    mount = np.zeros(3)
    args = (table, pool.vh, pool.sxy, 0.0, 0.0, 0.05, rr, aa, np.ones(2), mount)
    likelihood_and_score(*args, np.zeros(3), 0.05, 0.075, 1, 0.07)
    optimize(*args, np.zeros(3), 0.05, 0.075, 1, 0.07, 0.05, 0.05, 1)
    match_particles(table[None], *args[1:], np.zeros((1, 3)), 0.05, 0.075, 1, 0.07, 0.05, 0.05, 1, 0.0, np.zeros((1, 3)),
                    1.0, 0.0, 0.5, np.zeros((1, 3)), 16)
    gain_z(beam_likelihoods(*args, np.zeros(3), 0.05, 0.075, 1, 0.07), 16)
    proposal(*args, np.zeros(3), np.zeros(3), np.ones(3), 0.05, 0.075, 1, 0.07, 0.01, 0.01, 0.005, 0.005)
