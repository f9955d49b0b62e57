"""Pose-graph back ends: residual Jacobians, file formats, SPA and LAGO on synthetic and standard graphs."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from smokenav.algorithms.graph import PoseGraph, Residual, optimize, read_graph, write_graph
from smokenav.algorithms.graph.lago import lago
from smokenav.algorithms.graph.linearize import NormalEquations, _errors, chi2
from smokenav.datasets.registry import default_data_root

from smokenav.cli.main import main
from smokenav.core.errors import LogError, SmokenavError
from smokenav.core.geometry import se2_between


def synthetic(n: int = 60, loops: int = 40, noise: float = 0.0, seed: int = 0, anisotropic: bool = False
              ) -> tuple[PoseGraph, np.ndarray]:
    """A spiral that turns several full circles (so angles wrap), with chain edges and random loop edges."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    truth = np.column_stack([3.0 * np.cos(0.4 * t), 3.0 * np.sin(0.4 * t) + 0.05 * t, 0.4 * t + np.pi / 2])
    truth[:, 2] = (truth[:, 2] + np.pi) % (2 * np.pi) - np.pi
    i = np.r_[t[:-1], rng.integers(0, n, loops)]
    j = np.r_[t[1:], rng.integers(0, n, loops)]
    keep = i != j
    i, j = i[keep], j[keep]
    z = se2_between(truth[i], truth[j]) + noise * rng.standard_normal((i.size, 3)) * [1, 1, 0.1]
    info = np.tile(np.diag([100.0, 100.0, 400.0]), (i.size, 1, 1))
    if anisotropic:
        info[:, 0, 0], info[:, 0, 1], info[:, 1, 0], info[:, 0, 2], info[:, 2, 0] = 900.0, 30.0, 30.0, 5.0, 5.0
    guess = truth + np.column_stack([rng.normal(0, 0.3, (n, 2)), rng.normal(0, 0.2, n)])
    guess[0] = truth[0]
    return PoseGraph(np.arange(n) * 3 + 7, guess, i, j, z, info), truth


@pytest.mark.parametrize("kind", list(Residual))
def test_jacobians_match_finite_differences(kind: Residual) -> None:
    g, _ = synthetic(20, 10, noise=0.05, anisotropic=True)
    x = g.poses
    e0, a, b = _errors(g, x, kind, jacobians=True)
    assert a is not None and b is not None
    h = 1e-6
    for v in range(3):
        for which, jac in (("i", a), ("j", b)):
            xp = x.copy()
            rows = g.i if which == "i" else g.j
            # perturb one vertex at a time so an edge's two ends never move together
            for vert in np.unique(rows)[:5]:
                xp = x.copy()
                xp[vert, v] += h
                ep = _errors(g, xp, kind, jacobians=False)[0]
                sel = (rows == vert) & (g.i != g.j)
                other = g.j if which == "i" else g.i
                sel &= other != vert
                num = (ep[sel] - e0[sel]) / h
                np.testing.assert_allclose(num, jac[sel][:, :, v], atol=1e-4)


def test_residuals_agree_when_translation_information_is_isotropic() -> None:
    g, _ = synthetic(30, 20, noise=0.05)
    assert chi2(g, g.poses, Residual.G2O) == pytest.approx(chi2(g, g.poses, Residual.LAGO), rel=1e-12)
    ga, _ = synthetic(30, 20, noise=0.05, anisotropic=True)
    assert abs(chi2(ga, ga.poses, Residual.G2O) - chi2(ga, ga.poses, Residual.LAGO)) > 1e-3


@pytest.mark.parametrize("backend", ["spa", "lago"])
@pytest.mark.parametrize("kind", list(Residual))
def test_noise_free_graph_is_solved_exactly(backend: str, kind: Residual) -> None:
    g, truth = synthetic(80, 60, noise=0.0, anisotropic=True)
    res = optimize(g, backend, "file" if backend == "spa" else None, kind)
    assert res.chi2 < 1e-12
    err = se2_between(truth, res.poses)
    assert np.abs(err).max() < 1e-6


def test_lago_alone_is_exact_without_noise_and_needs_no_guess() -> None:
    g, truth = synthetic(80, 60, noise=0.0)
    wild = g.with_poses(np.zeros_like(g.poses))  # LAGO ignores the vertices except the fixed one
    wild.poses[0] = truth[0]
    est = lago(wild, Residual.LAGO).poses
    assert np.abs(se2_between(truth, est)).max() < 1e-9


def test_optimum_is_no_worse_than_the_truth_and_gradient_vanishes() -> None:
    g, truth = synthetic(80, 60, noise=0.02, seed=3)
    for kind in Residual:
        res = optimize(g, "spa", "odometry", kind)
        assert res.converged
        assert res.chi2 <= chi2(g, truth, kind) + 1e-9
        _, grad, _ = NormalEquations(g).build(res.poses, kind)
        assert np.abs(grad).max() < 1e-6 * max(1.0, res.chi2)


def test_fixed_vertex_does_not_move() -> None:
    g, _ = synthetic(40, 20, noise=0.05)
    moved = PoseGraph(g.ids, g.poses, g.i, g.j, g.z, g.info, fixed=5)
    res = optimize(moved, "spa", "file")
    np.testing.assert_array_equal(res.poses[5], g.poses[5])


@pytest.mark.parametrize("fmt", ["g2o", "toro"])
def test_file_round_trip(tmp_path: Path, fmt: str) -> None:
    g, _ = synthetic(25, 15, noise=0.05, anisotropic=True)
    path = write_graph(g, tmp_path / f"g.{fmt}", fmt)
    back = read_graph(path)
    assert back.source_format == fmt
    assert back.default_residual is (Residual.G2O if fmt == "g2o" else Residual.LAGO)
    np.testing.assert_array_equal(back.ids, g.ids)
    np.testing.assert_allclose(back.poses, g.poses, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(back.info, g.info, rtol=1e-8)
    np.testing.assert_array_equal(back.i, g.i)
    assert chi2(back, back.poses, Residual.G2O) == pytest.approx(chi2(g, g.poses, Residual.G2O), rel=1e-6)


def test_toro_information_order(tmp_path: Path) -> None:
    p = tmp_path / "t.graph"
    p.write_text("VERTEX2 0 0 0 0\nVERTEX2 1 1 0 0\nEDGE2 0 1 1 0 0 11 12 22 33 13 23\n")
    om = read_graph(p).info[0]
    np.testing.assert_array_equal(om, [[11, 12, 13], [12, 22, 23], [13, 23, 33]])
    q = tmp_path / "g.g2o"
    q.write_text("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nEDGE_SE2 0 1 1 0 0 11 12 13 22 23 33\n")
    np.testing.assert_array_equal(read_graph(q).info[0], om)


@pytest.mark.parametrize("text, fragment", [
    ("VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n", "names a vertex that is not defined"),
    ("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 0 0\n", "line 2"),
    ("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 0 0 x\n", "line 2"),
    ("VERTEX_SE2 0 0 0 nan\n", "non-finite"),
    ("VERTEX_SE3 0 0 0 0\n", "unknown tag"),
    ("", "no VERTEX_SE2"),
    ("VERTEX_SE2 0 0 0 0\nVERTEX2 1 0 0 0\n", "mixes"),
    # information not positive definite: zero, negative, indefinite (|Ixy| > sqrt(Ixx Iyy)); named by line and edge
    ("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nEDGE_SE2 0 1 1 0 0 0 0 0 0 0 0\n", "line 3: edge 0 -> 1"),
    ("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 -1 0 1\n", "not positive definite"),
    ("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 7 1 0 0\nEDGE_SE2 0 7 1 0 0 1 0 0 1 0 1\nEDGE_SE2 0 7 1 0 0 1 2 0 1 0 1\n",
     "line 4: edge 0 -> 7: the information matrix is not positive definite"),
    ("VERTEX2 0 0 0 0\nVERTEX2 1 1 0 0\nEDGE2 0 1 1 0 0 1 0 1 0 0 0\n", "not positive definite"),
])
def test_bad_files_name_the_file_and_line(tmp_path: Path, text: str, fragment: str) -> None:
    p = tmp_path / "bad.g2o"
    p.write_text(text)
    with pytest.raises(LogError) as err:
        read_graph(p)
    msg = str(err.value)
    assert "bad.g2o" in msg and fragment in msg and "\n" not in msg


def test_disconnected_graph_is_an_explained_error(tmp_path: Path) -> None:
    p = tmp_path / "d.g2o"
    p.write_text("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nVERTEX_SE2 2 2 0 0\n"
                 "EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n")
    with pytest.raises(SmokenavError, match="vertex 2 is not connected"):
        optimize(read_graph(p))
    assert main(["graph", "optimize", str(p)]) == 1


def test_cli_json_and_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    g, truth = synthetic(50, 30, noise=0.01)
    src = write_graph(g, tmp_path / "in.g2o")
    out = tmp_path / "out.g2o"
    assert main(["graph", "optimize", str(src), "--backend", "lago", "-o", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {"chi2", "iterations", "cpu_s"} <= set(d)
    assert d["chi2"] == pytest.approx(chi2(read_graph(out), read_graph(out).poses, Residual.G2O), rel=1e-6)
    assert d["chi2"] <= chi2(g, truth, Residual.G2O)
    assert main(["graph", "optimize", str(src), "--backend", "lago", "--init", "odometry"]) == 2


def _posegraphs() -> Path:
    root = Path(os.environ.get("SMOKENAV_POSEGRAPHS") or default_data_root().parent / "posegraph")
    if not (root / "input_M3500_g2o.g2o").exists():
        pytest.skip(f"standard pose graphs not found under {root} (set SMOKENAV_POSEGRAPHS)")
    return root


# reference optima from the README of the shared pose-graph folder (chi2 not halved)
SPA_FROM_ODOMETRY = [
    ("input_M3500_g2o.g2o", "g2o", 137.913), ("CSAIL_P_toro.graph", "lago", 40.5551),
    ("FR079_P_toro.graph", "lago", 38.845), ("sesync_city10000.g2o", "g2o", 511.985),
    ("gtsam_w100.graph", "lago", 1.13783), ("input_INTEL_g2o.g2o", "g2o", 215.830),
    ("input_INTEL_g2o.g2o", "lago", 214.171),
]


@pytest.mark.realdata
@pytest.mark.parametrize("name, residual, best", SPA_FROM_ODOMETRY)
def test_spa_from_odometry_reaches_the_reference_optimum(name: str, residual: str, best: float) -> None:
    g = read_graph(_posegraphs() / name)
    res = optimize(g, "spa", "odometry", Residual(residual))
    assert res.chi2 == pytest.approx(best, rel=1e-3)


@pytest.mark.realdata
@pytest.mark.parametrize("name, residual, best", SPA_FROM_ODOMETRY + [
    ("efpno_M3500a.g2o", "lago", 912.115), ("input_MITb_g2o.g2o", "g2o", 41.163),
    ("input_MITb_g2o.g2o", "lago", 39.601)])
def test_lago_then_refinement_reaches_the_reference_optimum(name: str, residual: str, best: float) -> None:
    g = read_graph(_posegraphs() / name)
    res = optimize(g, "lago", residual=Residual(residual))
    assert res.chi2 == pytest.approx(best, rel=1e-3)


def test_cli_options_change_what_is_optimised(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    g, _ = synthetic(60, 40, noise=0.02, seed=5, anisotropic=True)
    src = write_graph(g, tmp_path / "in.g2o")

    def run(*args: str) -> dict:
        assert main(["graph", "optimize", str(src), "--json", *args]) == 0
        return json.loads(capsys.readouterr().out)

    spa_odo = run()
    spa_lago = run("--init", "lago")
    raw = run("--backend", "lago", "--no-refine")
    lago_res = run("--residual", "lago")
    nothing = run("--init", "file", "--max-iterations", "0")
    assert spa_odo["init"] == "odometry" and spa_lago["init"] == "lago" and raw["iterations"] == 0
    assert spa_odo["chi2"] == pytest.approx(spa_lago["chi2"], rel=1e-6)  # one optimum, two starts
    assert raw["chi2"] >= spa_odo["chi2"] - 1e-9  # the linear estimate is not better than the optimum
    assert lago_res["residual"] == "lago" and abs(lago_res["chi2"] - spa_odo["chi2"]) > 1e-6  # anisotropic
    assert nothing["chi2"] == pytest.approx(chi2(g, g.poses, Residual.G2O))
    assert main(["graph", "optimize", str(src), "--max-iterations", "-1"]) == 2
