"""pytest-benchmark suite: grid kernels and CPU per scan of every built-in mapper (``make perf``).

The pinned small log is the ideal simulated ``mrl-arena`` trial 1 (805 scans of 682 beams), built in
memory; its map score goes into ``extra_info``. The real-log cases (Intel: 13,631 scans of 180
beams; tinySLAM exp2: 641 scans of 682 beams) run when the shared logs are present and skip
otherwise (gmapping on Intel takes a few minutes, karto and lago one: deselect them with
``-k "not gmapping and not karto and not lago"`` for a quick run); Intel's Kümmerle relations error goes into ``extra_info``. Each mapper case times one
whole run (the median over rounds is the figure to quote); ``cpu_ms_per_scan`` in ``extra_info``
is the framework's own per-scan CPU measurement of the last round.
"""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pytest

from smokenav.algorithms.coreslam import CoreSlamMapper
from smokenav.algorithms.gmapping import GmappingMapper
from smokenav.algorithms.hector import HectorMapper
from smokenav.algorithms.karto import KartoMapper
from smokenav.algorithms.lagoslam import LagoSlamMapper
from smokenav.algorithms.kernels import MapPyramid, UpdateModel, gauss_newton_match, update_rays, warmup
from smokenav.algorithms.kernels.holes import rmhc_search
from smokenav.algorithms.odometry import OdometryMapper
from smokenav.algorithms.params import with_overrides
from smokenav.algorithms.runner import Stage, run_mapper
from smokenav.core.geometry import Pose2D
from smokenav.datasets.registry import DatasetRegistry
from smokenav.metrics.trajectory import ate

MAPPERS = {
    "hector": (HectorMapper, []),
    "hector-odom": (HectorMapper, ["use_odometry=true"]),
    "coreslam": (CoreSlamMapper, []),
    "gmapping": (GmappingMapper, []),
    "karto": (KartoMapper, []),
    "lago": (LagoSlamMapper, []),
    "odometry": (OdometryMapper, []),
}


@functools.lru_cache(maxsize=1)
def _arena():
    from smokenav.datasets.sim.simulate import simulate_trial, to_log

    sim = simulate_trial("mrl-arena", "1", seed=0)
    return sim, to_log(sim)


def _stage(key: str) -> Stage:
    cls, sets = MAPPERS[key]
    return Stage(cls.name, cls, with_overrides(cls.Params(), sets, cls.name))


@pytest.mark.parametrize("key", list(MAPPERS))
def test_mapper_on_the_ideal_arena(benchmark, key) -> None:
    from smokenav.metrics.mapscore import score_map

    sim, log = _arena()
    warmup()
    res = benchmark.pedantic(run_mapper, args=(log, _stage(key)), rounds=3, iterations=1)
    s = score_map(res.output.grid, sim.world.ground_truth_map())
    benchmark.extra_info.update(knn_error_cells=s.knn_error_cells, reverse_error_cells=s.reverse_error_cells,
                                cpu_ms_per_scan=res.summary()["cpu_ms_per_scan_mean"], scans=res.scans)
    # what was timed made the arena's map: the bounds of the mapper tests (tests/test_mappers.py)
    assert s.converged and s.knn_error_cells <= 6.0, s.as_dict()
    assert ate(res.output.trajectory, sim.truth).translation_m.rmse <= 0.05


# Intel relations error (m) each mapper reaches in the default bench (0.068 hector with odometry, 0.057
# gmapping, 0.021 karto, 0.023 lago), with headroom; hector without odometry (7.9 m) and coreslam (1.8 m)
# do not map Intel and have no bound. The odometry baseline scores 7.4 m.
RELATIONS_BOUND_M = {("intel", "hector-odom"): 0.1, ("intel", "gmapping"): 0.1, ("intel", "karto"): 0.05,
                     ("intel", "lago"): 0.05}


def _real(name: str):
    from smokenav.datasets.open import open_log

    r = DatasetRegistry.default().resolve(name)
    if not r.available:
        pytest.skip(f"{r.log} not found (set SMOKENAV_DATA)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return r, open_log(name)


@pytest.mark.parametrize("key", ["hector", "hector-odom", "coreslam", "gmapping", "karto", "lago"])
@pytest.mark.parametrize("dataset", ["intel", "tinyslam-exp2"])
def test_mapper_on_real_logs(benchmark, dataset, key) -> None:
    r, log = _real(dataset)
    warmup()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = benchmark.pedantic(run_mapper, args=(log, _stage(key)), rounds=1, iterations=1)
    benchmark.extra_info.update(cpu_ms_per_scan=res.summary()["cpu_ms_per_scan_mean"], cpu_s=res.cpu_s,
                                scans=res.scans)
    # CPU per scan along the log (smokenav.metrics.growth): last quarter over first, trend, the back end's share
    from smokenav.metrics.growth import cpu_growth

    g = cpu_growth(res.scan_cpu_ns, res.output.info.get("backend_runs", []))
    benchmark.extra_info.update(cpu_growth_ratio=g.ratio, cpu_growth_trend=g.trend, backend_share=g.backend_share,
                                backend_exponent=g.backend_exponent)
    if r.relations is not None and r.relations.exists():
        from smokenav.datasets.relations import read_relations
        from smokenav.metrics.relations import relations_error

        e = relations_error(res.output.trajectory, read_relations(r.relations))
        benchmark.extra_info.update(relations_trans_mean_m=e.trans_abs_mean, relations_rot_mean_deg=e.rot_abs_mean_deg)
        bound = RELATIONS_BOUND_M.get((dataset, key))
        if bound is not None:  # the timed run mapped the log as well as it does in the bench (odometry: 7.4 m)
            assert e.matched == e.total and e.trans_abs_mean <= bound, (e.trans_abs_mean, bound)
    assert res.scans == len(log)


def _scan(n: int = 682) -> tuple[np.ndarray, np.ndarray]:
    a = np.linspace(-2.09, 2.09, n)
    r = 2.0 + 1.5 * np.abs(np.sin(3 * a))
    return np.column_stack((r * np.cos(a), r * np.sin(a))), np.ones(n, bool)


def test_kernel_ray_update_682_beams(benchmark) -> None:
    pts, hit = _scan()
    lo = np.zeros((400, 400), np.float32)
    pr = np.full((400, 400), 0.5, np.float32)
    mark = np.zeros((400, 400), np.int32)
    warmup()
    counter = iter(range(1, 10**9))
    benchmark(lambda: update_rays(lo, pr, mark, next(counter), -10.0, -10.0, 0.05, 0.0, 0.0, pts, hit,
                                  -0.4, 2.2, -50.0, 50.0, np.ones(0, np.float32)))
    assert (lo > 0).any()


def test_kernel_gauss_newton_3_levels(benchmark) -> None:
    pts, hit = _scan()
    maps = MapPyramid(0.05, 3)
    maps.integrate((0.0, 0.0), pts, hit, UpdateModel())
    warmup()

    def match():
        xi = np.array([0.05, -0.03, 0.02])
        for k in (2, 1, 0):
            g = maps[k]
            xi, _ = gauss_newton_match(g.prob, g.origin_x, g.origin_y, g.resolution, pts, np.ones(0), xi, 5 if k == 0 else 3, 0.2)
        return xi

    xi = benchmark(match)
    assert abs(xi[0]) < 0.05


def test_kernel_rmhc_1000(benchmark) -> None:
    from smokenav.algorithms.coreslam import CoreSlamParams, _HoleMap
    from smokenav.algorithms.beams import Beams

    pts, _ = _scan()
    m = _HoleMap(0.05, (0.0, 0.0), 20.0)
    for _ in range(5):
        m.draw(Beams(pts, np.zeros((0, 2)), (0.0, 0.0)), Pose2D(), CoreSlamParams())
    warmup()
    best = benchmark(lambda: rmhc_search(m.m, m.origin_x, m.origin_y, 0.05, pts, np.array([0.05, -0.03, 0.02]),
                                         0.1, 0.35, 1000, np.uint64(7))[0])
    assert abs(best[0]) < 0.1


def test_kernel_likelihood_field_400x400(benchmark) -> None:
    from smokenav.algorithms.kernels import distance_map, likelihood_field

    rng = np.random.default_rng(0)
    occ = rng.random((400, 400)) < 0.01
    lf = benchmark(lambda: likelihood_field(distance_map(occ, 0.05, 1.0), 0.1))
    assert lf.max() == pytest.approx(1.0)


@pytest.mark.parametrize("dataset", ["intel", "aces", "mit-csail"])
def test_gmapping_in_its_own_process(benchmark, dataset, tmp_path) -> None:
    """gmapping (30 particles, seed 0) as ``smokenav run`` runs it, in a child process, so that its peak RSS
    (``ru_maxrss``) is that run's alone, interpreter and imports included, and its user+sys CPU the whole
    process's (imports and the bag read too). ``extra_info``: the mapping CPU, the process CPU, the peak RSS and
    the relations error, the figures the README compares with openslam_gmapping's."""
    import json
    import resource
    import subprocess
    import sys
    from pathlib import Path

    from smokenav.datasets.relations import read_relations
    from smokenav.metrics.relations import relations_error
    from smokenav.core.trajectory import Trajectory2D

    r = DatasetRegistry.default().resolve(dataset)
    if not r.available:
        pytest.skip(f"{r.log} not found (set SMOKENAV_DATA)")
    exe = Path(sys.executable).with_name("smokenav")
    rounds = iter(range(10**6))
    got: dict[str, float] = {}

    def run() -> None:
        out = tmp_path / f"run{next(rounds)}"
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        p = subprocess.run([str(exe), "run", "gmapping", dataset, "--json", "-o", str(out)], capture_output=True,
                           text=True, timeout=3600)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        assert p.returncode == 0, p.stderr[-2000:]
        s = json.loads(p.stdout.strip().splitlines()[-1])
        got.update(mapping_cpu_s=s["cpu_s"], peak_rss_mb=s["peak_rss_mb"],
                   process_cpu_s=(after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime))
        got["out"] = str(out)

    benchmark.pedantic(run, rounds=1, iterations=1)
    out = Path(str(got.pop("out")))
    benchmark.extra_info.update(got)
    if r.relations is not None and r.relations.exists():
        e = relations_error(Trajectory2D.from_tum(out / "trajectory.tum"), read_relations(r.relations))
        benchmark.extra_info.update(relations_trans_mean_m=e.trans_abs_mean)
        assert e.matched == e.total and e.trans_abs_mean <= 0.1, e.trans_abs_mean  # the bench's 0.046-0.058 m
    # the memory bound, on the logs it names
    assert dataset == "aces" or got["peak_rss_mb"] <= 400.0, got
