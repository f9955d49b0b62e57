"""``smokenav diagnose-validate``: blind cases, the summary against the targets, resuming, and the report."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import pandas as pd
import pytest
from smokenav.diagnose.valsummary import summarise

ARGS = ["--kind", "which", "--trials", "2", "--effects", "range-bias,odom-systematic", "--duration", "20",
        "--mappers", "odometry", "--refine", "0", "--jobs", "2"]


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "smokenav.cli.main", *args], capture_output=True, text=True, timeout=900)


def test_validation_runs_blind_cases_resumes_and_reaches_the_report(tmp_path: Path) -> None:
    out = tmp_path / "res" / "validation" / "which"
    p = _cli("diagnose-validate", *ARGS, "-o", str(out), "--json")
    assert p.returncode == 0, p.stderr
    lines = [x for x in p.stdout.splitlines() if x.strip()]
    assert len(lines) == 1
    body = json.loads(lines[0])
    assert body == json.loads((out / "summary.json").read_text())
    rows = [json.loads(x) for x in (out / "cases.jsonl").read_text().splitlines()]
    assert len(rows) == 2 and {r["effect"] for r in rows} == {"range-bias", "odom-systematic"}
    # the summary is the rows' (recomputed here), and a range bias over a whole route is found and fitted
    s = body["summary"]
    assert s == json.loads(json.dumps(summarise("which", rows).as_dict()))
    bias = next(r for r in rows if r["effect"] == "range-bias")
    assert bias["ok"] and bias["named"] == "range-bias" and max(bias["param_error"].values()) < 0.2, bias
    assert s["right"] == sum(r["ok"] for r in rows if r["observable"])
    assert (out / "validation.md").read_text().count("\n| 0:") + (out / "validation.md").read_text().count(
        "\n| 1:") == 2

    # a rerun does nothing new; a row cut by an interrupt is run again, with the same result
    before = (out / "cases.jsonl").read_text()
    assert _cli("diagnose-validate", *ARGS, "-o", str(out)).returncode == 0
    assert (out / "cases.jsonl").read_text() == before
    first, second = before.splitlines()
    (out / "cases.jsonl").write_text(first + "\n" + second[: len(second) // 2])
    assert _cli("diagnose-validate", *ARGS, "-o", str(out)).returncode == 0
    again = [json.loads(x) for x in (out / "cases.jsonl").read_text().splitlines()]
    assert again == rows, "the re-run case gives the same row (seeded)"

    # the same folder with other settings is refused in one line, before any work
    p = _cli("diagnose-validate", *[a if a != "20" else "30" for a in ARGS], "-o", str(out))
    assert p.returncode == 2 and "other settings" in p.stderr and len(p.stderr.strip().splitlines()) == 1

    # the bench report of the results folder carries the validation table
    from smokenav.bench.runner import run_suite
    from smokenav.bench.suite import load_suite

    suite = tmp_path / "tiny.yaml"
    suite.write_text(textwrap.dedent("""
        name: tiny
        timeout_s: 120
        datasets: [{label: arena, log: "sim:mrl-arena:1"}]
        mappers: [odometry]
        seeds: [0]
        metrics: [trajectory]
    """))
    run_suite(load_suite(suite), tmp_path / "res", jobs=1, progress=False)
    p = _cli("report", str(tmp_path / "res"), "-o", str(tmp_path / "rep"))
    assert p.returncode == 0, p.stderr
    table = pd.read_csv(tmp_path / "rep" / "tables" / "diagnosis_validation.csv", index_col=0)
    assert list(table["validation"]) == ["which"] and int(table["cases"].iloc[0]) == 2
    rate = table["right %"].iloc[0]
    assert math.isclose(rate, 100.0 * s["rate"])
    assert "Blind validation of the diagnosis" in (tmp_path / "rep" / "report.md").read_text()


@pytest.mark.parametrize(("args", "needle"), [
    (["--trials", "0"], "--trials 0"),
    (["--effects", "gremlins"], "gremlins"),
    (["--mappers", "no-such-mapper"], "no-such-mapper"),
    (["--refine", "-1"], "--refine"),
    (["--kind", "pairs", "--reference", "estimate"], "--reference estimate"),
])
def test_validation_refuses_bad_options_in_one_line(tmp_path: Path, args: list[str], needle: str) -> None:
    p = _cli("diagnose-validate", *args, "-o", str(tmp_path / "v"))
    assert p.returncode in (1, 2) and needle in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert not (tmp_path / "v" / "cases.jsonl").exists()


def test_summaries_count_what_they_say() -> None:
    rows = [
        {"observable": True, "ok": True, "param_error": {"s": 0.1}, "gaps": {"karto/ate_m": {"before": 0.2, "after": 0.02},
                                                                         "karto/knn_cells": {"before": 0.1, "after": 0.5}}},
        {"observable": True, "ok": False, "param_error": {}, "gaps": {"karto/ate_m": {"before": 0.1, "after": 0.1}}},
        {"observable": False, "ok": False, "param_error": {}, "gaps": {"karto/ate_m": {"before": 1.0, "after": 0.0}}},
    ]
    s = summarise("which", rows)
    assert (s.cases, s.observable, s.right, s.out_of) == (3, 2, 1, 2)
    assert s.gaps == 2, "the kNN gap of 0.1 cells is below the noise floor; the unobservable case is left out"
    assert s.median_gap_closed == pytest.approx((0.9 + 0.0) / 2) and s.median_param_error == pytest.approx(0.1)
    assert s.meets_targets() is False


def test_summaries_count_the_cases_named_with_a_parameter_on_the_edge_of_its_range() -> None:
    rows = [
        {"observable": True, "ok": False, "param_error": {}, "on_bound": ["Eb"], "params": {"Ed": 0.94, "Eb": 0.5}},
        {"observable": True, "ok": True, "param_error": {"p": 0.1}, "on_bound": ["p"], "params": {"p": 1.0}},
        {"observable": True, "ok": True, "param_error": {"s": 0.1}, "on_bound": [], "params": {"s": 0.2}},
        {"observable": False, "ok": False, "param_error": {}, "on_bound": ["Ed"], "params": {"Ed": 2.0}},
        {"observable": True, "ok": True, "param_error": {"s": 0.1}, "params": {"s": 0.2}},  # written before the flag
    ]
    s = summarise("which", rows)
    assert (s.on_edge, s.on_edge_wrong) == (2, 1), "the unobservable case is left out, as from every count"
