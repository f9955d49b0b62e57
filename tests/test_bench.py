"""The benchmark runner: suites, isolation of failing plugins, resume after SIGKILL, Dask, report."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from smokenav.bench.evaluate import cpu_load_series
from smokenav.bench.runner import run_suite
from smokenav.bench.suite import SuiteError, load_suite, parse_suite, shipped_suites

from smokenav.cli.main import main

TINY = """
name: tiny
timeout_s: 120
memory_limit_mb: 3000
datasets: [{label: arena, log: "sim:mrl-arena:1"}]
mappers: [odometry, {name: hector, label: hector-3}]
seeds: [0]
"""


def write(tmp_path: Path, text: str, name: str = "suite.yaml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_shipped_suites_load_and_expand() -> None:
    assert {"default", "study", "real", "quick"} <= set(shipped_suites())
    runs = {n: load_suite(n).runs() for n in ("study", "real", "quick", "default")}
    assert len(runs["default"]) == len(runs["study"]) + len(runs["real"])
    assert {r.mapper.label for r in runs["real"]} == {"hector", "hector-odom", "coreslam", "gmapping", "karto",
                                                          "lago", "odometry"}
    assert any("+odom-systematic" in r.dataset.log for r in runs["study"])


def test_the_robustness_suite_spans_worlds_lasers_and_odometry_levels() -> None:
    """The robustness issue's suite: at least 30 generated worlds of every kind, each at three odometry levels,
    the four laser models, every mapper, and no world among the seeds the defaults were set on (below 100)."""
    import re

    runs = load_suite("robustness").runs()
    logs = {r.dataset.log for r in runs}
    worlds = {re.match(r"sim:(gen-[a-z-]+-(\d+)):", log).group(1) for log in logs}
    assert len(worlds) >= 30
    assert {w.rsplit("-", 1)[0] for w in worlds} == {f"gen-{k}" for k in ("office", "repeated-rooms", "corridor",
                                                                          "loop", "clutter", "hall")}
    assert min(int(w.rsplit("-", 1)[1]) for w in worlds) >= 100
    assert {log.split("@")[1].split("+")[0] for log in logs} == {"180-512", "urg-240", "utm-270", "360"}
    for w in worlds:
        assert len({log for log in logs if log.startswith(f"sim:{w}:")}) == 3, w
    assert {r.mapper.label for r in runs} == {"hector", "hector-odom", "coreslam", "gmapping", "karto", "lago",
                                              "odometry"}
    assert all(":twice:" in log for log in logs)


@pytest.mark.parametrize("doc,needle", [
    ({"datasets": ["a"], "mappers": ["m"], "seed": [1]}, "unknown key 'seed'"),
    ({"datasets": ["a"], "mappers": [{"name": "m", "parms": {}}]}, "mappers[0]: unknown key 'parms'"),
    ({"datasets": ["a"], "mappers": ["m"], "metrics": ["speed"]}, "unknown metric 'speed'"),
    ({"datasets": ["a"], "mappers": ["m"], "seeds": [1.5]}, "seeds: must be a list of integers"),
    ({"datasets": ["a"]}, "needs both datasets and mappers"),
    ({"datasets": ["a"], "mappers": ["m"], "timeout_s": -1}, "timeout_s: must be a positive number"),
    ({"datasets": ["a"], "mappers": [{"name": "m", "params": {"x": [1]}}]}, "params.x: must be a number"),
    # found by fuzzing: keys of mixed types (YAML reads `1,5` as a key 1) made the message a TypeError
    ({"datasets": [{"label": "a", 1: "x", "log": "b"}], "mappers": ["m"]}, "unknown key 1"),
    ({"datasets": ["a"], "mappers": [{"name": "m", 5: "h", "label": "x"}]}, "unknown key 5"),
    ({"datasets": ["a"], "mappers": ["m"], 7: 1, "seedz": 2}, "unknown key 7"),
    ({"datasets": ["a"], "mappers": ["m"], "timeout_s": None}, "timeout_s: must be a positive number"),
])
def test_schema_errors_name_the_file_and_the_entry(doc, needle) -> None:
    with pytest.raises(SuiteError) as info:
        parse_suite(doc, Path("mine.yaml"))
    assert str(info.value).startswith("mine.yaml: ") and needle in str(info.value)


def test_include_cycle_is_an_error(tmp_path) -> None:
    write(tmp_path, "include: [b.yaml]\n", "a.yaml")
    write(tmp_path, "include: [a.yaml]\n", "b.yaml")
    with pytest.raises(SuiteError, match="includes itself"):
        load_suite(tmp_path / "a.yaml")


def test_cpu_load_is_cpu_per_window_of_log_time() -> None:
    stamps = (np.arange(100) * 0.1 * 1e9).astype(np.int64)  # 10 Hz for 10 s
    cpu = np.full(100, 10_000_000, dtype=np.int64)  # 10 ms a scan
    t, load = cpu_load_series(stamps, cpu)
    np.testing.assert_allclose(load, 10.0)  # 10 % of one core
    assert t[0] == 0.0 and len(t) == 10
    cpu[50:60] = 50_000_000
    _, load = cpu_load_series(stamps, cpu)
    assert load[5] == pytest.approx(50.0) and load[4] == pytest.approx(10.0)


def _columns_that_must_agree(df: pd.DataFrame) -> pd.DataFrame:
    keep = ["key", "status", "dataset", "mapper", "seed", "scans", "scans_processed", "knn_error_cells",
            "reverse_error_cells", "ate_rmse_m", "map_converged"]
    return df[keep].sort_values("key").reset_index(drop=True)


def test_a_suite_runs_resumes_and_reports(tmp_path, capsys) -> None:
    suite = load_suite(write(tmp_path, TINY))
    res = tmp_path / "res"
    table = run_suite(suite, res, jobs=2, progress=False)
    assert list(table["status"]) == ["ok", "ok"]
    err = capsys.readouterr().err  # the runs in progress are shown as they start, not only when done
    for m in ("odometry", "hector-3"):
        assert err.index(f"bench: started {m} on arena (seed 0)") < err.index(f"] {m} on arena (seed 0)"), err
    # 0.05 m maps on the 0.01 m ground truth, resampled by centres: a perfect one scores about 2.6 cells
    assert table["knn_error_cells"].max() < 3.0 and table["ate_rmse_m"].max() < 0.01
    for key in table["key"]:
        d = res / "runs" / key
        for f in ("map.pgm", "map.yaml", "trajectory.tum", "timing.csv", "run.json", "metrics.json", "cpu_load.csv"):
            assert (d / f).exists(), f
    again = run_suite(suite, res, jobs=2, progress=False)
    assert json.loads((res / "bench.json").read_text())["ran"] == 0  # nothing redone
    pd.testing.assert_frame_equal(_columns_that_must_agree(table), _columns_that_must_agree(again))
    # the report
    assert main(["report", str(res), "-o", str(tmp_path / "rep")]) == 0
    html = (tmp_path / "rep" / "index.html").read_text()
    assert "kNN map error" in html and "data:image/png;base64," in html and "Table IV" in html
    knn = pd.read_csv(tmp_path / "rep" / "tables" / "knn_error.csv", index_col=0)
    assert set(knn.columns) == {"ground-truth cell (m)", "odometry", "hector-3"} and list(knn.index) == ["arena"]
    assert knn.loc["arena", "ground-truth cell (m)"] == pytest.approx(0.01)  # mrl-arena's ground truth
    assert (tmp_path / "rep" / "tables" / "cpu_load.tex").read_text().lstrip().startswith("\\begin{table}")


def _plugin_site(root: Path, package: str, source: str, entry_points: dict[str, str]) -> Path:
    """A folder holding one importable plugin package and its distribution metadata (``smokenav.mappers``
    entry points ``name = package:Class``), to put on sys.path or PYTHONPATH."""
    site = root / "site"
    pkg = site / package
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text(textwrap.dedent(source))
    dist = site / f"{package}-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {package}\nVersion: 0.1\n")
    lines = "".join(f"{name} = {package}:{cls}\n" for name, cls in entry_points.items())
    (dist / "entry_points.txt").write_text("[smokenav.mappers]\n" + lines)
    return site


@pytest.fixture()
def bad_plugins(tmp_path, monkeypatch):
    site = _plugin_site(tmp_path, "fakebench", """
        import os, signal, time
        import numpy as np
        from smokenav.algorithms.odometry import OdometryMapper

        class Raises(OdometryMapper):
            name = "raises"
            def process(self, frame):
                if frame.index == 5:
                    raise RuntimeError("sensor model exploded")
                return super().process(frame)

        class Hangs(OdometryMapper):
            name = "hangs"
            def process(self, frame):
                if frame.index == 5:
                    time.sleep(3600)
                return super().process(frame)

        class Leaks(OdometryMapper):
            name = "leaks"
            hoard = []
            def process(self, frame):
                self.hoard.append(np.ones(25_000_000))  # 200 MB a scan, kept
                return super().process(frame)

        class Segfaults(OdometryMapper):
            name = "segfaults"
            def process(self, frame):
                if frame.index == 5:
                    os.kill(os.getpid(), signal.SIGSEGV)
                return super().process(frame)
    """, {"raises": "Raises", "hangs": "Hangs", "leaks": "Leaks", "segfaults": "Segfaults",
          "broken": "DoesNotExist"})
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(site), os.environ.get("PYTHONPATH")])))
    import smokenav.algorithms.plugins as plugins

    monkeypatch.setattr(plugins, "_default", None)
    return site


def test_failing_hanging_leaking_and_crashing_plugins_are_failed_rows(tmp_path, bad_plugins) -> None:
    suite = load_suite(write(tmp_path, """
        name: hostile
        timeout_s: 25
        memory_limit_mb: 1200
        datasets: [{label: arena, log: "sim:mrl-arena:1"}]
        mappers: [raises, hangs, leaks, segfaults, broken, odometry]
    """))
    table = run_suite(suite, tmp_path / "res", jobs=2, progress=False).set_index("mapper")
    assert table.loc["odometry", "status"] == "ok"
    expect = {
        "raises": "failed in process() on scan 5",
        "hangs": "did not finish within the 25 s timeout",
        "leaks": "exceeded the memory limit of 1200 MB",
        "segfaults": "worker died from signal SIGSEGV",
        "broken": "has no attribute",
    }
    for mapper, needle in expect.items():
        assert table.loc[mapper, "status"] == "failed", mapper
        assert needle in table.loc[mapper, "error"], (mapper, table.loc[mapper, "error"])
    assert "sensor model exploded" in table.loc["raises", "error"]
    # what went wrong is kept beside the row: the traceback of a raise, the worker's stderr of a crash
    runs = tmp_path / "res" / "runs"
    tb = (runs / table.loc["raises", "key"] / "traceback.txt").read_text()
    assert "Traceback" in tb and "RuntimeError: sensor model exploded" in tb and "fakebench" in tb
    assert (runs / table.loc["segfaults", "key"] / "stderr.txt").is_file()


def test_sigkill_midway_loses_no_finished_run_and_redoes_none(tmp_path) -> None:
    path = write(tmp_path, """
        name: killme
        datasets:
          - {label: a1, log: "sim:mrl-arena:1"}
          - {label: a2, log: "sim:mrl-arena:2"}
          - {label: a3, log: "sim:mrl-arena:3"}
        mappers: [odometry, hector]
    """)
    res = tmp_path / "res"
    cmd = [sys.executable, "-m", "smokenav.cli.main", "bench", str(path), "-o", str(res), "--jobs", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    runs = res / "runs"
    deadline = time.monotonic() + 240
    finished: list[Path] = []
    while time.monotonic() < deadline and proc.poll() is None:
        finished = [d for d in runs.glob("*") if not d.name.startswith(".")] if runs.exists() else []
        if len(finished) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the bench finished before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = {d.name: (d / "status.json").stat().st_mtime_ns for d in finished}
    assert len(before) >= 2
    time.sleep(8)  # let an orphaned worker publish, if one was running
    done_now = {d.name for d in runs.glob("*") if not d.name.startswith(".")}
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    table = pd.read_csv(res / "results.csv")
    assert len(table) == 6 and set(table["status"]) == {"ok"}
    for name, mtime in before.items():  # finished runs were neither lost nor redone
        assert (runs / name / "status.json").stat().st_mtime_ns == mtime
    assert json.loads((res / "bench.json").read_text())["ran"] == 6 - len(done_now)
    assert not [d for d in runs.glob(".*") if d.is_dir()]  # no temporary directories left behind


def test_no_worker_outlives_a_bench_killed_outright(tmp_path) -> None:
    """SIGKILL to the bench alone (not its group: the workers have sessions of their own) takes the running
    workers with it."""
    import psutil

    path = write(tmp_path, """
        name: orphans
        datasets:
          - {label: a1, log: "sim:mrl-arena:1"}
          - {label: a2, log: "sim:mrl-arena:2"}
        mappers: [hector, gmapping]
    """)
    cmd = [sys.executable, "-m", "smokenav.cli.main", "bench", str(path), "-o", str(tmp_path / "res"), "--jobs", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    workers: list[psutil.Process] = []
    while time.monotonic() < deadline and proc.poll() is None and not workers:
        workers = [c for c in psutil.Process(proc.pid).children(recursive=True)
                   if "smokenav.bench.worker" in " ".join(c.cmdline())]
        time.sleep(0.05)
    assert workers, "no worker started"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    _, alive = psutil.wait_procs(workers, timeout=10)
    assert not alive, [w.pid for w in alive]


def test_dask_gives_the_same_table_as_the_local_pool(tmp_path) -> None:
    distributed = pytest.importorskip("distributed")
    suite = load_suite(write(tmp_path, TINY))
    local = run_suite(suite, tmp_path / "local", jobs=2, progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        remote = run_suite(suite, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
    pd.testing.assert_frame_equal(_columns_that_must_agree(local), _columns_that_must_agree(remote))
    assert set(remote["status"]) == {"ok"}


def test_dask_workers_need_no_shared_filesystem(tmp_path) -> None:
    """Workers in their own processes and folders get each log by content and return the run to the client:
    nothing on the worker reads the client's paths, and the table is the local pool's."""
    distributed = pytest.importorskip("distributed")
    suite = load_suite(write(tmp_path, TINY))
    local = run_suite(suite, tmp_path / "local", jobs=2, progress=False)
    wdir = tmp_path / "worker-space"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, protocol="tcp",
                                  host="127.0.0.1", dashboard_address=None, local_directory=str(wdir)) as cluster:
        remote = run_suite(suite, tmp_path / "client", scheduler=cluster.scheduler_address, progress=False)
    pd.testing.assert_frame_equal(_columns_that_must_agree(local), _columns_that_must_agree(remote))
    assert set(remote["status"]) == {"ok"}
    for key in remote["key"]:
        run = tmp_path / "client" / "runs" / key
        assert (run / "map.yaml").is_file() and (run / "metrics.json").is_file()  # returned to the client
        logged = json.loads((run / "run.json").read_text())["log"]["path"]
        assert str(wdir) in logged, logged  # the worker mapped its own copy of the log
        m = json.loads((run / "metrics.json").read_text())
        assert m["gt_map"] == local.set_index("key").loc[key, "gt_map"]  # the client's references in the row
    assert not [d for d in (tmp_path / "client" / "runs").glob(".*") if d.is_dir()]


def test_bench_cli_lists_suites_and_runs(capsys, tmp_path) -> None:
    assert main(["bench", "--list"]) == 0
    assert "quick" in capsys.readouterr().out
    assert main(["bench", "quick", "--list"]) == 0
    assert "mrl-arena-1-real" in capsys.readouterr().out
    assert main(["bench", "nosuch", "-o", str(tmp_path)]) == 2
    assert "no suite 'nosuch'" in capsys.readouterr().err


SMOKE = """
name: smoke-tiny
timeout_s: 300
datasets:
  - {label: late2, log: "sim:r32-arena:smoke-late-2"}
mappers: [odometry]
filters: [[], [smokenav]]
seeds: [0]
metrics: [map, trajectory, cpu]
"""


def test_the_report_keeps_filter_chains_apart_and_shows_the_layer(tmp_path) -> None:
    res = tmp_path / "res"
    table = run_suite(load_suite(write(tmp_path, SMOKE, "smoke.yaml")), res, jobs=2, progress=False)
    assert list(table["status"]) == ["ok", "ok"]
    filtered = table[table["filters"] == "smokenav"].iloc[0]
    layer = pd.read_csv(res / "runs" / filtered["key"] / "layer.csv")
    assert len(layer) == filtered["scans"] and (layer["sonar"] + layer["dropped"]).sum() > 0
    assert ((layer["laser"] + layer["sonar"] + layer["dropped"]) == layer["beams"]).all()
    assert not (res / "runs" / table[table["filters"] == "-"].iloc[0]["key"] / "layer.csv").exists()
    assert main(["report", str(res), "-o", str(tmp_path / "rep")]) == 0
    knn = pd.read_csv(tmp_path / "rep" / "tables" / "knn_error.csv", index_col=0)
    assert set(knn.columns) - {"ground-truth cell (m)"} == {"odometry", "smokenav → odometry"}, \
        "a filter chain is its own column"
    assert knn.loc["late2", "odometry"] != knn.loc["late2", "smokenav → odometry"]
    smoke = pd.read_csv(tmp_path / "rep" / "tables" / "smoke_layer.csv")
    assert list(smoke["filters"]) == ["-", "smokenav"] and smoke["knn_vs_alone"].notna().sum() == 1
    assert (tmp_path / "rep" / "tables" / "layer_cpu.csv").exists()
    figs = {p.name for p in (tmp_path / "rep" / "figures").iterdir()}
    assert {"layer_000.png", "smoke_maps_000.png"} <= figs


def test_the_registration_offset_tells_a_map_registered_in_the_right_place_from_a_misplaced_one(tmp_path: Path) -> None:
    from smokenav.algorithms.odometry import OdometryMapper
    from smokenav.algorithms.runner import Stage, run_mapper
    from smokenav.bench.evaluate import evaluate
    from smokenav.datasets.sim.simulate import simulate_trial, to_log

    from smokenav.core.trajectory import Trajectory2D

    sim = simulate_trial("mrl-arena", "1")
    res = run_mapper(to_log(sim), Stage("odometry", OdometryMapper, OdometryMapper.Params()), 0)
    gt_map = sim.world.ground_truth_map().save(tmp_path / "gt")
    truth = sim.truth.to_tum(tmp_path / "truth.tum")
    traj = res.output.trajectory
    args = (np.zeros(0, np.int64), np.zeros(0, np.int64), ("map", "trajectory"), gt_map, truth)
    good, _ = evaluate(res.output.grid, traj, *args)
    assert good["map_registration_offset_m"] < res.output.grid.resolution  # within a cell of the map
    # the same map with a path 0.5 m off it: the map is registered where its walls are, the path elsewhere
    moved = Trajectory2D(traj.stamps_ns, traj.poses + [0.0, 0.5, 0.0], traj.frame_id)
    bad, _ = evaluate(res.output.grid, moved, *args)
    assert bad["map_registration_offset_m"] == pytest.approx(0.5, abs=0.03)
    assert bad["ate_rmse_m"] < 0.02  # the trajectory alone cannot tell: its rigid alignment absorbs the shift


@pytest.mark.parametrize(("stage", "where"), [
    ("mappers: [{name: odometry, params: {resolution: 0.01}}]\nfilters: [[]]", "no parameter 'resolution'"),
    ("mappers: [odometry]\nfilters: [[{name: range-limit, params: {max_range: -1.0}}]]", "below its minimum"),
    ("mappers: [{name: gmapping, preset: sonr}]\nfilters: [[]]", "no preset 'sonr'"),
    ("mappers: [kartoo]\nfilters: [[]]", "no mapper named 'kartoo'; available: .*karto"),  # was a failed row, exit 0
    ("mappers: [odometry]\nfilters: [[range-limt]]", "no filter named 'range-limt'"),
])
def test_a_suite_with_a_bad_parameter_stops_before_any_log_is_prepared(tmp_path: Path, stage: str, where: str) -> None:
    suite = load_suite(write(tmp_path, "name: typo\ndatasets: [{label: a, log: 'sim:mrl-arena:1'}]\n" + stage
                             + "\nseeds: [0]\nmetrics: [map]\n"))
    with pytest.raises(SuiteError, match=where) as err:
        run_suite(suite, tmp_path / "out", progress=False)
    assert "suite.yaml" in str(err.value) and "\n" not in str(err.value)
    assert not (tmp_path / "out").exists(), "nothing written, nothing simulated"


def test_log_warnings_reach_the_results_table_and_the_report(tmp_path) -> None:
    """They reached only run.json: a log without /tf_static (mount assumed identity) and without odometry."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from synth import write_synth_bag

    bag = tmp_path / "bare.bag"
    write_synth_bag(bag, scans=15, odom="none", tf_static=False)
    suite = load_suite(write(tmp_path, f"""
        name: warned
        datasets: [{{label: bare, log: "{bag}"}}]
        mappers: [odometry]
        metrics: [trajectory]
    """))
    table = run_suite(suite, tmp_path / "res", jobs=1, progress=False)
    text = table.loc[0, "log_warnings"]
    assert table.loc[0, "status"] == "ok" and "odometry" in text and "mount" in text, text
    assert main(["report", str(tmp_path / "res"), "-o", str(tmp_path / "rep")]) == 0
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "Log warnings" in md and "mount" in md


def test_a_rescore_or_a_relabel_reuses_the_mapping_and_never_a_stale_score(tmp_path, monkeypatch) -> None:
    """The run key covered only part of what makes a row: an edited scorer, another metrics list or other labels
    silently reused old rows. Now the mapping is keyed apart from its scoring, and labels come from the suite."""
    from smokenav.bench import keys, runner

    first = load_suite(write(tmp_path, """
        name: first
        datasets: [{label: arena, log: "sim:mrl-arena:1"}]
        mappers: [odometry]
        metrics: [map, trajectory]
    """))
    res = tmp_path / "res"
    a = run_suite(first, res, jobs=1, progress=False)
    assert a.loc[0, "status"] == "ok" and a.loc[0, "knn_error_cells"] > 0
    # other labels and fewer metrics: the same mapping, scored again, under the new names
    second = load_suite(write(tmp_path, """
        name: second
        datasets: [{label: arena-renamed, log: "sim:mrl-arena:1"}]
        mappers: [{name: odometry, label: dead-reckoning}]
        metrics: [trajectory]
    """, "second.yaml"))
    b = run_suite(second, res, jobs=1, progress=False)
    assert json.loads((res / "bench.json").read_text())["ran"] == 0  # nothing mapped again
    assert b.loc[0, "key"] == a.loc[0, "key"]
    assert (b.loc[0, "dataset"], b.loc[0, "mapper"]) == ("arena-renamed", "dead-reckoning")
    assert "knn_error_cells" not in b or pd.isna(b.loc[0, "knn_error_cells"])  # not a stale map score
    assert b.loc[0, "ate_rmse_m"] == pytest.approx(a.loc[0, "ate_rmse_m"], abs=1e-6)  # TUM text precision
    assert b.loc[0, "eval_key"] != a.loc[0, "eval_key"]
    # an edited scorer: rescored from the run's files, with the scorer's new result
    calls: list[int] = []
    real = runner.rescore_run

    def counting(*args, **kw):
        calls.append(1)
        return real(*args, **kw)

    monkeypatch.setattr(keys, "scoring_version", lambda: "edited-scorer")
    monkeypatch.setattr(runner, "scoring_version", lambda: "edited-scorer")
    monkeypatch.setattr(runner, "rescore_run", counting)
    c = run_suite(second, res, jobs=1, progress=False)
    assert calls == [1] and json.loads((res / "bench.json").read_text())["ran"] == 0
    assert c.loc[0, "ate_rmse_m"] == pytest.approx(a.loc[0, "ate_rmse_m"], abs=1e-6)
    d = run_suite(second, res, jobs=1, progress=False)  # and once rescored, it is current
    assert calls == [1] and d.loc[0, "eval_key"] == c.loc[0, "eval_key"]


def test_the_run_key_covers_realtime_playback_and_a_plugins_own_source(tmp_path, bad_plugins) -> None:
    from smokenav.bench.keys import plugin_identity, run_key
    import smokenav.algorithms.plugins as plugins

    base = run_key("log", "odometry", {}, [], 0)
    assert run_key("log", "odometry", {}, [], 0, realtime=True) != base
    assert run_key("log", "odometry", {}, [], 0, plugins=("builtin",)) == base  # built-ins: in the code version
    assert plugin_identity("mapper", "odometry") == "builtin"
    before = plugin_identity("mapper", "raises")
    assert before.startswith("fakebench==0.1:")
    src = bad_plugins / "fakebench" / "__init__.py"
    src.write_text(src.read_text().replace("sensor model exploded", "sensor model exploded again"))
    plugins._default = None  # a new process would see the edit
    import sys

    sys.modules.pop("fakebench", None)
    after = plugin_identity("mapper", "raises")
    assert after != before and after.startswith("fakebench==0.1:")
    assert run_key("log", "raises", {}, [], 0, plugins=(after,)) != run_key("log", "raises", {}, [], 0,
                                                                               plugins=(before,))


def _live_worker(c) -> bool:
    """A bench worker that is running (a child may exit between being listed and being asked)."""
    import psutil

    try:
        return "smokenav.bench.worker" in " ".join(c.cmdline()) and c.status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_ctrl_c_stops_the_bench_and_its_workers_at_once_and_keeps_what_finished(tmp_path, bad_plugins, sig) -> None:
    """Ctrl-C waited for the running jobs (up to the suite's timeout) before killing them, since the workers
    have sessions of their own and the pool was waited on first. Killed runs are not failed rows: a restart
    runs them. (Two runs hang for an hour, so the bench is surely mid-suite when it is interrupted.) SIGTERM
    stops it the same way, and either leaves the table of the runs that finished, which the report marks as
    partial."""
    import psutil

    path = write(tmp_path, """
        name: interrupt
        timeout_s: 600
        datasets:
          - {label: a1, log: "sim:mrl-arena:1"}
          - {label: a2, log: "sim:mrl-arena:2"}
        mappers: [odometry, hangs]
        metrics: [trajectory]
    """)
    res = tmp_path / "res"
    cmd = [sys.executable, "-m", "smokenav.cli.main", "bench", str(path), "-o", str(res), "--jobs", "2"]
    # stderr to a file, not a pipe: nobody reads a pipe until the bench ends, and the bench's progress lines
    # fill its 64 kB under load, so the bench blocked writing and never reached its exit (a 60 s timeout in CI)
    err = tmp_path / "stderr.txt"
    # Ctrl-C as a terminal delivers it: SIGINT at its default disposition in the bench. A test runner started as a
    # background job of a shell without job control (`( make test & )`) ignores SIGINT and the bench would inherit
    # that: Python then installs no KeyboardInterrupt handler and the signal is dropped
    with err.open("wb") as sink:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=sink, start_new_session=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 240
    workers: list[psutil.Process] = []
    done: list[Path] = []
    while time.monotonic() < deadline and proc.poll() is None:
        workers = [c for c in psutil.Process(proc.pid).children(recursive=True) if _live_worker(c)]
        done = [d for d in (res / "runs").glob("*") if not d.name.startswith(".")] if (res / "runs").exists() else []
        if len(workers) == 2 and len(done) == 2:  # both odometry runs finished, both hanging runs in progress
            break
        time.sleep(0.1)
    assert len(workers) == 2 and len(done) == 2 and proc.poll() is None, "could not catch the bench mid-suite"
    kept = {d.name: (d / "status.json").stat().st_mtime_ns for d in done}
    t0 = time.monotonic()
    os.kill(proc.pid, sig)
    try:
        code = proc.wait(timeout=60)
    except subprocess.TimeoutExpired:  # say where it is stuck: the CLI prints its threads' stacks on SIGUSR1
        os.kill(proc.pid, signal.SIGUSR1)
        time.sleep(2.0)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        pytest.fail("the bench did not stop within 60 s of Ctrl-C; its threads:\n" + err.read_text()[-6000:])
    stopped_s = time.monotonic() - t0
    _, alive = psutil.wait_procs(workers, timeout=2)
    assert code == 130 and not alive, (code, [w.pid for w in alive], err.read_text()[-2000:])
    assert stopped_s < 5.0, stopped_s  # not the 600 s timeout of the hanging runs
    runs = {d.name: json.loads((d / "status.json").read_text())["status"] for d in (res / "runs").glob("*")
            if not d.name.startswith(".")}
    assert runs == {name: "ok" for name in kept}, runs  # nothing recorded for the interrupted runs
    for name, mtime in kept.items():
        assert (res / "runs" / name / "status.json").stat().st_mtime_ns == mtime
    table = pd.read_csv(res / "results.csv")
    assert sorted(table["key"]) == sorted(kept) and set(table["status"]) == {"ok"}, table
    bench = json.loads((res / "bench.json").read_text())
    assert bench["interrupted"] and bench["not_run"] == 2 and bench["runs"] == 4, bench
    assert main(["report", str(res), "-o", str(tmp_path / "rep")]) == 0
    assert "Partial: 2 of the suite's 4 runs have no result yet" in (tmp_path / "rep" / "report.md").read_text()


def test_two_benches_on_one_results_folder_map_each_run_once(tmp_path, monkeypatch) -> None:
    """A restart (or a second bench) beside a live worker ran the same job again. One lock per run key: the
    second waits and takes the first's result."""
    site = _plugin_site(tmp_path, "countbench", """
        import os, time
        from smokenav.algorithms.odometry import OdometryMapper

        class Counted(OdometryMapper):
            name = "counted"
            def __init__(self, *a, **k):
                super().__init__(*a, **k)
                with open(os.environ["COUNT_FILE"], "a") as f:
                    f.write("mapped\\n")
                time.sleep(2.0)  # long enough for the second bench to reach the same run
    """, {"counted": "Counted"})
    count = tmp_path / "count.txt"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(site), os.environ.get("PYTHONPATH")])),
           "COUNT_FILE": str(count)}
    path = write(tmp_path, """
        name: twice
        datasets:
          - {label: a1, log: "sim:mrl-arena:1"}
          - {label: a2, log: "sim:mrl-arena:2"}
        mappers: [counted]
        metrics: [trajectory]
    """)
    res = tmp_path / "res"
    cmd = [sys.executable, "-m", "smokenav.cli.main", "bench", str(path), "-o", str(res), "--jobs", "2"]
    errs = [tmp_path / "a.err", tmp_path / "b.err"]  # files, not pipes that nobody reads until the end
    with errs[0].open("wb") as ea, errs[1].open("wb") as eb:
        a = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=ea)
        b = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=eb)
    assert a.wait(timeout=300) == 0 and b.wait(timeout=300) == 0, [e.read_text()[-2000:] for e in errs]
    assert count.read_text().count("mapped") == 2  # two runs, each mapped once
    table = pd.read_csv(res / "results.csv")
    assert len(table) == 2 and set(table["status"]) == {"ok"}


def test_a_worker_spawned_as_ctrl_c_lands_is_killed_too(tmp_path, monkeypatch) -> None:
    """kill_all looked at the live workers while a thread was between spawning one and registering it: that
    worker outlived the Ctrl-C, and the bench, whose exit joins the thread, waited for its timeout. Here the
    Ctrl-C lands right after the spawn; the worker must still die at once."""
    import threading

    import psutil
    from smokenav.bench import isolate

    real = subprocess.Popen
    spawned: list[int] = []

    def popen(*args, **kwargs):
        child = real(["sleep", "600"], start_new_session=True)
        spawned.append(child.pid)
        ctrl_c = threading.Thread(target=isolate.kill_all)
        ctrl_c.start()
        ctrl_c.join(0.5)  # blocks on the registry's lock if spawning and registering are one step
        return child

    monkeypatch.setattr(isolate.subprocess, "Popen", popen)
    isolate.STOPPING.clear()
    try:
        t0 = time.monotonic()
        row = isolate.run_isolated({"runs_dir": str(tmp_path / "runs"), "key": "k"}, timeout_s=30.0,
                                   memory_limit_mb=1e9)
        took = time.monotonic() - t0
    finally:
        isolate.STOPPING.clear()
    assert row["status"] == "interrupted"
    assert took < 10.0, took  # not the 30 s timeout
    assert not psutil.pid_exists(spawned[0]) or psutil.Process(spawned[0]).status() == psutil.STATUS_ZOMBIE


def test_missing_simulations_are_simulated_in_parallel_children_bit_for_bit(tmp_path, monkeypatch, capsys) -> None:
    """The bench simulates a suite's missing logs ``jobs`` at a time in child processes; each bag is the one the
    bench's own process would have written, and a second call finds nothing missing."""
    from smokenav.bench.prepare import missing_simulations, simulate_missing
    from smokenav.datasets.open import simulated_log

    refs = ["sim:mrl-arena:1", "sim:mrl-arena:1+range-noise", "sim:mrl-arena:1", "intel"]
    monkeypatch.setenv("SMOKENAV_CACHE", str(tmp_path / "parallel"))
    assert missing_simulations(refs) == refs[:2]  # distinct, sim: only
    assert simulate_missing(refs, jobs=2) == 2
    err = capsys.readouterr().err
    assert "simulating 2 logs into the cache, 2 at a time" in err and "[2/2]" in err, err
    assert missing_simulations(refs) == []
    parallel = sorted((tmp_path / "parallel" / "sim").glob("*.bag"))
    assert len(parallel) == 2
    for ref in refs[:2]:
        bag = simulated_log(ref, tmp_path / "here")
        twin = tmp_path / "parallel" / "sim" / bag.name
        assert twin.read_bytes() == bag.read_bytes(), ref
        truth = bag.with_name(bag.stem + "_truth.tum")
        assert twin.with_name(truth.name).read_bytes() == truth.read_bytes(), ref


def test_a_malformed_simulated_log_stops_the_bench_before_any_log_is_simulated(tmp_path, monkeypatch) -> None:
    from smokenav.core.errors import UsageError

    monkeypatch.setenv("SMOKENAV_CACHE", str(tmp_path / "cache"))
    suite = load_suite(write(tmp_path, TINY.replace(
        'datasets: [{label: arena, log: "sim:mrl-arena:1"}]',
        'datasets: [{label: arena, log: "sim:mrl-arena:1"}, {label: bad, log: "sim:mrl-arena:1+no-such-effect"}]')))
    with pytest.raises(UsageError, match="no-such-effect"):
        run_suite(suite, tmp_path / "res", jobs=2, progress=False)
    assert not list((tmp_path / "cache").glob("sim/*.bag"))


def test_the_progress_never_counts_more_runs_running_than_jobs(tmp_path, capsys) -> None:
    """A worker's thread takes the next run as soon as its run returns, before the main thread has counted that
    run done: the count of runs running must not include it."""
    suite = load_suite(write(tmp_path, TINY.replace("mappers: [odometry, {name: hector, label: hector-3}]",
                                                    "mappers: [odometry]").replace("seeds: [0]", "seeds: [0, 1, 2, 3]")))
    table = run_suite(suite, tmp_path / "res", jobs=1, progress=False)
    assert list(table["status"]) == ["ok"] * 4
    err = capsys.readouterr().err
    counts = [int(line.rsplit("(", 1)[1].split()[0]) for line in err.splitlines() if line.startswith("bench: started")]
    assert counts == [1, 1, 1, 1], err
