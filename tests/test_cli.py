"""The smokenav command: help everywhere, exit codes, one-line errors."""

import json
import subprocess
import sys

import pytest
from synth import write_synth_bag

from smokenav.cli.main import main

def _subcommands(parser=None, prefix=()) -> list[list[str]]:
    """Every command path of the CLI, walked from the parser, so a new command cannot miss --help."""
    import argparse

    from smokenav.cli.main import build_parser

    parser = parser or build_parser()
    out = [list(prefix)]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out += _subcommands(sub, (*prefix, name))
    return out


SUBCOMMANDS = _subcommands()


@pytest.mark.parametrize("cmd", SUBCOMMANDS, ids=lambda c: " ".join(c) or "top")
def test_help_on_every_command(cmd, capsys) -> None:
    assert len(SUBCOMMANDS) > 15 and ["graph", "optimize"] in SUBCOMMANDS
    assert main([*cmd, "--help"]) == 0
    assert "usage: smokenav" in capsys.readouterr().out


def test_usage_errors_exit_2(capsys) -> None:
    assert main([]) == 2
    assert main(["log", "frobnicate"]) == 2
    assert main(["log", "info", "x.bag", "--no-return", "bogus"]) == 2
    assert "unknown no-return encoding" in capsys.readouterr().err


def test_missing_file_is_one_line_exit_1(tmp_path, capsys) -> None:
    assert main(["log", "info", str(tmp_path / "nope.bag")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("smokenav: error:") and "nope.bag" in err[0]


def test_log_info_json(tmp_path, capsys) -> None:
    write_synth_bag(tmp_path / "a.bag")
    assert main(["log", "info", str(tmp_path / "a.bag"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert {"scans", "odometry", "duration_s", "beams", "fov_deg", "no_return"} <= set(info)
    assert info["scans"] == 40 and info["beams"] == 91


def test_topic_override(tmp_path, capsys) -> None:
    write_synth_bag(tmp_path / "a.bag")
    assert main(["log", "info", str(tmp_path / "a.bag"), "--topic", "scan=/base_scan"]) == 1
    assert "topic /base_scan" in capsys.readouterr().err
    assert main(["log", "info", str(tmp_path / "a.bag"), "--topic", "nonsense"]) == 2


def test_log_import_and_bad_format(tmp_path, capsys) -> None:
    src = tmp_path / "x.clf"
    src.write_text("FLASER 3 1.0 2.0 3.0 0 0 0 0 0 0 10.5 host 0\n")
    assert main(["log", "import", str(src), "-o", str(tmp_path / "x.bag")]) == 0
    assert (tmp_path / "x.bag").exists()
    assert main(["log", "import", str(tmp_path / "x.txt"), "-o", str(tmp_path / "y.bag")]) == 2


def test_datasets_list_reports_absent_data(tmp_path, capsys) -> None:
    assert main(["datasets", "list", "--data", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["data_root"] == str(tmp_path)
    assert {d["name"] for d in out["datasets"]} >= {"intel", "aces", "mit-csail", "tinyslam-exp2"}
    assert not any(d["present"] for d in out["datasets"])


def test_console_script_runs() -> None:
    r = subprocess.run([sys.executable, "-m", "smokenav.cli.main", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("smokenav ")


def test_simulate_command(tmp_path, capsys) -> None:
    assert main(["simulate", "--help"]) == 0
    assert main(["simulate", "--list-effects"]) == 0
    assert "odom-systematic" in capsys.readouterr().out
    assert main(["simulate", "mrl-arena", "--effect", "latency:x=1", "-o", str(tmp_path / "a.bag")]) == 2
    assert "unknown parameter 'x'" in capsys.readouterr().err
    assert main(["simulate", "nowhere", "-o", str(tmp_path / "a.bag")]) == 2
    assert main(["simulate", "glass-corridor", "--trial", "2", "--effect", "odom-systematic:Ed=1.01,Eb=1.02",
                 "--effect", "latency:s=0.05", "--seed", "3", "-o", str(tmp_path / "g.bag")]) == 0
    for f in ("g.bag", "g_map.yaml", "g_map.pgm", "g_truth.tum", "g_manifest.json"):
        assert (tmp_path / f).exists(), f
    man = json.loads((tmp_path / "g_manifest.json").read_text())
    assert [e["name"] for e in man["effects"]] == ["odom-systematic", "latency"]
    assert man["effects"][0]["params"]["Ed"] == 1.01 and man["seed"] == 3 and len(man["bag_sha256"]) == 64
    assert main(["log", "info", str(tmp_path / "g.bag"), "--json"]) == 0


def test_open_log_of_a_simulated_trial() -> None:
    from smokenav.datasets import open_log

    log = open_log("sim:glass-corridor:1")
    assert len(log) > 500 and log.ground_truth is not None


def test_score_commands(tmp_path, capsys) -> None:
    import numpy as np

    from smokenav.core.geometry import Pose2D
    from smokenav.core.grid import OccupancyGrid
    from smokenav.core.trajectory import Trajectory2D
    from smokenav.datasets.sim.worlds import scenario

    gt = scenario("mrl-arena").world.ground_truth_map(0.05)
    gt.save(tmp_path / "gt.yaml")
    OccupancyGrid(gt.prob, gt.resolution, Pose2D(2.0, 1.0, 0.7).compose(gt.origin)).save(tmp_path / "m.yaml")
    assert main(["score", str(tmp_path / "m.yaml"), "--ground-truth", str(tmp_path / "gt.yaml"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"knn_error_cells", "knn_error_m", "transform", "converged"} <= set(out)
    assert out["knn_error_cells"] == 0.0 and out["converged"] is True
    assert abs(out["transform"]["theta"] + 0.7) < 1e-3
    assert main(["score", str(tmp_path / "nope.yaml"), "--ground-truth", str(tmp_path / "gt.yaml")]) == 1
    assert main(["score", str(tmp_path / "m.yaml"), "--ground-truth", str(tmp_path / "gt.yaml"), "--no-search"]) == 2

    stamps = np.arange(5, dtype=np.int64) * 1_000_000_000
    poses = np.column_stack((np.arange(5.0), np.zeros(5), np.zeros(5)))
    Trajectory2D(stamps, poses).to_tum(tmp_path / "t.tum")
    (tmp_path / "r.relations").write_text("0.0 1.0 1.0 0 0 0 0 0\n1.0 3.0 2.5 0 0 0 0 0\n7.0 8.0 1 0 0 0 0 0\n")
    assert main(["score-trajectory", str(tmp_path / "t.tum"), "--relations", str(tmp_path / "r.relations"),
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"trans_abs_mean", "trans_abs_std", "rot_abs_mean_deg", "rot_abs_std_deg", "matched", "total"} <= set(out)
    assert (out["matched"], out["total"]) == (2, 3)
    assert abs(out["trans_abs_mean"] - 0.25) < 1e-12  # errors 0 and 0.5 m
    assert main(["score-trajectory", str(tmp_path / "t.tum"), "--reference", str(tmp_path / "t.tum")]) == 0
    assert main(["score-trajectory", str(tmp_path / "t.tum")]) == 2


def test_every_json_output_is_one_line_of_strict_json(capsys) -> None:
    """--json prints one line that a line-reading pipeline can parse; NaN is null, not the non-JSON NaN."""
    import json as _json

    from smokenav.cli.common import print_json

    print_json({"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": 2}})
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    assert _json.loads(out, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c))) == \
        {"a": None, "b": [1.0, None], "c": {"d": 2}}
