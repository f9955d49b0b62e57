"""Output paths are checked before any work: one-line errors, no traceback, no input overwritten (issue 17)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest
from smokenav.cli.main import main
from smokenav.core.errors import UsageError
from smokenav.core.outputs import check_output_dir, check_output_file
from synth import write_synth_bag


@pytest.fixture()
def bag(tmp_path: Path) -> Path:
    p = tmp_path / "in.bag"
    write_synth_bag(p, scans=20)
    return p


@pytest.fixture()
def no_mapping(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Counts run_mapper calls: a refused output must be refused before any mapping starts."""
    calls: list[int] = []
    import smokenav.algorithms.runner as runner

    real = runner.run_mapper

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(runner, "run_mapper", counting)
    return calls


def _one_line_error(capsys: pytest.CaptureFixture[str], *fragments: str) -> None:
    err = capsys.readouterr().err.strip()
    assert err.startswith("smokenav: error:") and "\n" not in err and "Traceback" not in err, err
    for f in fragments:
        assert f in err, (f, err)


def test_run_refuses_a_bad_output_before_mapping(tmp_path: Path, bag: Path, no_mapping: list[int],
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    assert main(["run", "odometry", str(bag), "-o", str(a_file)]) == 2
    _one_line_error(capsys, "file.txt", "not a folder")
    assert main(["run", "odometry", str(bag), "-o", str(a_file / "sub" / "dir")]) == 2
    _one_line_error(capsys, "which is a file")
    assert main(["run", "odometry", str(bag), "-o", str(bag)]) == 2  # the input itself
    _one_line_error(capsys, "in.bag")
    assert main(["run", "odometry", str(bag), "-o", str(tmp_path)]) == 2  # holds the input (and is not empty)
    _one_line_error(capsys, str(tmp_path))
    assert no_mapping == []
    assert a_file.read_text() == "x"


def test_an_unwritable_location_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """What a read-only folder or mount does to the probe (root ignores permission bits, so it is simulated)."""
    ro = tmp_path / "ro"
    ro.mkdir()
    real = tempfile.mkstemp

    def refusing(*a, dir=None, **k):  # noqa: A002
        if dir is not None and Path(dir) == ro:
            raise PermissionError(13, "Permission denied")
        return real(*a, dir=dir, **k)

    monkeypatch.setattr(tempfile, "mkstemp", refusing)
    with pytest.raises(UsageError, match="cannot write in .*ro.*Permission denied"):
        check_output_dir(ro / "run")
    with pytest.raises(UsageError, match="cannot write"):
        check_output_file(ro / "out.bag")
    check_output_dir(tmp_path / "elsewhere")  # the probe itself passes where writing works


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders: the probe test above covers it")
def test_a_read_only_folder_is_refused(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(UsageError, match="cannot write"):
            check_output_dir(ro / "run")
    finally:
        ro.chmod(0o755)


def test_a_run_directory_holds_one_runs_files(tmp_path: Path, bag: Path, capsys: pytest.CaptureFixture[str]
                                              ) -> None:
    out = tmp_path / "run"
    assert main(["run", "odometry", str(bag), "-o", str(out)]) == 0
    (out / "trajectory_online.tum").write_text("stale\n")  # e.g. left by a gmapping run
    capsys.readouterr()
    assert main(["run", "odometry", str(bag), "-o", str(out)]) == 2
    _one_line_error(capsys, "not empty", "--overwrite")
    assert main(["run", "odometry", str(bag), "-o", str(out), "--overwrite"]) == 0
    assert not (out / "trajectory_online.tum").exists() and (out / "run.json").is_file()
    # --overwrite never clears a folder that is not a run directory
    other = tmp_path / "notes"
    other.mkdir()
    (other / "thesis.tex").write_text("x")
    capsys.readouterr()
    assert main(["run", "odometry", str(bag), "-o", str(other), "--overwrite"]) == 2
    _one_line_error(capsys, "run.json")
    assert (other / "thesis.tex").read_text() == "x"


def test_log_import_never_writes_over_its_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    clf = tmp_path / "a.clf"
    lines = [f"FLASER 5 1 1 1 1 1 {0.1 * k:.3f} 0.0 0.0 {0.1 * k:.3f} 0.0 0.0 {1000 + k} host 0.5" for k in range(5)]
    clf.write_text("\n".join(lines) + "\n")
    before = clf.read_bytes()
    assert main(["log", "import", str(clf), "-o", str(clf)]) == 2
    _one_line_error(capsys, "a.clf", "input")
    assert clf.read_bytes() == before
    assert main(["log", "import", str(clf), "-o", str(tmp_path)]) == 2  # a folder, for a ROS 1 bag
    _one_line_error(capsys, "is a folder")
    assert main(["log", "import", str(clf), "-o", str(tmp_path / "a.bag")]) == 0


def test_simulate_refuses_a_folder_for_a_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path / "DIR"
    d.mkdir()
    assert main(["simulate", "mrl-arena", "-o", str(d)]) == 2
    _one_line_error(capsys, "is a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["DIR"]  # no DIR.bag beside it


def test_graph_optimize_and_bench_refuse_their_inputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    g = tmp_path / "g.g2o"
    g.write_text("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n")
    before = g.read_text()
    assert main(["graph", "optimize", str(g), "-o", str(g)]) == 2
    _one_line_error(capsys, "g.g2o", "input")
    assert g.read_text() == before
    assert main(["graph", "optimize", str(g), "-o", str(tmp_path / "g.g2o" / "x.g2o")]) == 2
    _one_line_error(capsys, "which is a file")
    a_file = tmp_path / "f"
    a_file.write_text("x")
    assert main(["bench", "quick", "-o", str(a_file)]) == 2
    _one_line_error(capsys, "not a folder")
    assert main(["report", str(tmp_path), "-o", str(tmp_path / "r")]) == 2
    _one_line_error(capsys, "results.csv")


def test_run_reports_progress_in_plain_lines_off_a_terminal(tmp_path: Path, bag: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "odometry", str(bag), "-o", str(tmp_path / "r")]) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("odometry: ") and "scans, ETA" in ln]
    assert len(lines) >= 5 and lines[0].startswith("odometry: 2/20 scans"), err
