"""Every reader of outside data, fuzzed: nothing escapes but smokenav's own error type (one line), and no input
file is ever modified. Each starts from a valid file and mutates it: bytes flipped, cut short, lines dropped,
duplicated or swapped, tokens replaced by other text (numbers, words, NaN, huge values, nothing).

Examples per property: FUZZ_EXAMPLES (default 40, or 14,000 under ``HYPOTHESIS_PROFILE=long``, run by hand).
"""

from __future__ import annotations

import gzip
import hashlib
import os
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from smokenav.core.errors import SmokenavError

LONG = os.environ.get("HYPOTHESIS_PROFILE") == "long"
EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "14000" if LONG else "40"))
fuzz = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

tokens = st.one_of(st.sampled_from(["", "nan", "inf", "-inf", "1e309", "-0", "0", "1", "-1", "999999999999",
                                    "0x10", "1,5", "VERTEX_SE2", "EDGE_SE2", "FLASER", "ODOM", "image:", "[", "]",
                                    "{", "}", ":", "- ", "\t", "null", "true", "~"]),
                   st.text(max_size=8), st.floats(allow_nan=True, allow_infinity=True).map(repr))


@st.composite
def text_mutation(draw: st.DrawFn, text: str) -> str:
    lines = text.splitlines()
    for _ in range(draw(st.integers(1, 4))):
        if not lines:
            lines = [""]
        op = draw(st.sampled_from(["token", "token", "drop", "dup", "swap", "cut", "insert"]))
        i = draw(st.integers(0, len(lines) - 1))
        if op == "token":
            words = lines[i].split(" ")
            j = draw(st.integers(0, len(words) - 1))
            words[j] = draw(tokens)
            lines[i] = " ".join(words)
        elif op == "drop":
            del lines[i]
        elif op == "dup":
            lines.insert(i, lines[i])
        elif op == "swap":
            k = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[k] = lines[k], lines[i]
        elif op == "cut":
            lines = lines[:i] + [lines[i][: draw(st.integers(0, len(lines[i])))]]
        else:
            lines.insert(i, " ".join(draw(st.lists(tokens, max_size=12))))
    return "\n".join(lines) + ("\n" if draw(st.booleans()) else "")


byte_mutation = st.tuples(st.lists(st.tuples(st.integers(0, 10**7), st.integers(0, 255)), max_size=8),
                          st.one_of(st.none(), st.integers(0, 10**7)))


def _bytes(data: bytes, mutation: tuple[list[tuple[int, int]], int | None]) -> bytes:
    out = bytearray(data)
    muts, cut = mutation
    for pos, val in muts:
        if out:
            out[pos % len(out)] = val
    if cut is not None:
        out = out[: cut % (len(out) + 1)]
    return bytes(out)


def _digest(paths: list[Path]) -> list[str]:
    out = []
    for p in paths:
        files = sorted(f for f in p.rglob("*") if f.is_file()) if p.is_dir() else [p]
        out.append(hashlib.sha256(b"".join(f.name.encode() + f.read_bytes() for f in files)).hexdigest())
    return out


def _clean(call: Callable[[], object], inputs: list[Path]) -> None:
    """``call`` reads ``inputs``: it returns or raises a one-line SmokenavError, and leaves them unchanged."""
    before = _digest(inputs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            call()
        except SmokenavError as exc:
            assert "\n" not in str(exc), str(exc)
    assert _digest(inputs) == before, "a reader modified its input"


# --- seeds ------------------------------------------------------------------------------------------------------

G2O = "\n".join(["VERTEX_SE2 0 0 0 0", "VERTEX_SE2 1 1 0 0.1", "VERTEX_SE2 2 2 0.1 0.2",
                 "EDGE_SE2 0 1 1 0 0.1 100 0 0 100 0 1000", "EDGE_SE2 1 2 1 0.1 0.1 100 0 0 100 0 1000",
                 "EDGE_SE2 0 2 2 0.1 0.2 50 0 0 50 0 500", "FIX 0"]) + "\n"
TORO = "\n".join(["VERTEX2 0 0 0 0", "VERTEX2 1 1 0 0.1", "EDGE2 0 1 1 0 0.1 100 0 100 1000 0 0"]) + "\n"
TUM = "".join(f"{1000 + 0.1 * k:.9f} {0.1 * k:.4f} {0.01 * k:.4f} 0 0 0 {np.sin(0.05 * k):.6f} "
              f"{np.cos(0.05 * k):.6f}\n" for k in range(8))
RELATIONS = "".join(f"{1000 + k:.6f} {1000.5 + k:.6f} 0.1 0.02 0 0 0 0.03\n" for k in range(6))
CARMEN = "\n".join(["# CARMEN log", "PARAM robot_length 0.5 nohost 0"]
                   + [f"FLASER 5 1.0 1.1 1.2 1.3 1.4 {0.1 * k:.3f} 0.0 0.0 {0.1 * k:.3f} 0.0 0.0 1000.{k:06d} "
                      "host 0.5" for k in range(4)]
                   + [f"ODOM {0.1 * k:.3f} 0.0 0.0 0.1 0.0 0.0 1000.{k:06d}5 host 0.5" for k in range(4)]) + "\n"
TINY = "".join(f"{100000 * k} {10 * k} {10 * k} " + " ".join(["1000"] * 12) + "\n" for k in range(4))
SUITE = """name: fuzzed
description: a suite
timeout_s: 60
datasets:
  - {label: a, log: "sim:mrl-arena:1"}
mappers: [odometry, {name: hector, label: h, params: {map_resolution: 0.05}}]
filters: [[], [{name: range-limit, params: {max_range: 4.0}}]]
seeds: [0, 1]
metrics: [map, trajectory]
"""


def _map(tmp: Path) -> tuple[bytes, str]:
    from smokenav.core.grid import OccupancyGrid

    prob = np.full((6, 7), np.nan, dtype=np.float32)
    prob[2, 1:6] = 1.0
    prob[3:5, 2:4] = 0.0
    y = OccupancyGrid(prob, 0.05).save(tmp / "seed.yaml")
    return (tmp / "seed.pgm").read_bytes(), y.read_text()


# --- the properties -----------------------------------------------------------------------------------------------

@fuzz
@given(st.data())
def test_graph_files_fail_cleanly(tmp_path: Path, data: st.DataObject) -> None:
    from smokenav.algorithms.graph import read_graph

    seed, name = data.draw(st.sampled_from([(G2O, "g.g2o"), (TORO, "t.graph")]))
    p = tmp_path / name
    p.write_text(data.draw(text_mutation(seed)))
    _clean(lambda: read_graph(p), [p])


@fuzz
@given(st.data())
def test_tum_and_relations_files_fail_cleanly(tmp_path: Path, data: st.DataObject) -> None:
    from smokenav.core.trajectory import Trajectory2D
    from smokenav.datasets.relations import read_relations

    tum = tmp_path / "t.tum"
    tum.write_text(data.draw(text_mutation(TUM)))
    rel = tmp_path / "r.relations"
    rel.write_text(data.draw(text_mutation(RELATIONS)))
    _clean(lambda: Trajectory2D.from_tum(tum), [tum])
    _clean(lambda: read_relations(rel), [rel])


@fuzz
@given(st.data())
def test_map_yaml_and_pgm_fail_cleanly(tmp_path: Path, data: st.DataObject) -> None:
    from smokenav.core.grid import OccupancyGrid

    pgm, yaml = _map(tmp_path)
    y = tmp_path / "m.yaml"
    y.write_text(data.draw(text_mutation(yaml)).replace("seed.pgm", "m.pgm"))
    img = tmp_path / "m.pgm"
    img.write_bytes(_bytes(pgm, data.draw(byte_mutation)) if data.draw(st.booleans()) else pgm)
    _clean(lambda: OccupancyGrid.load(y), [y, img])


@fuzz
@given(st.data())
def test_carmen_and_tinyslam_logs_fail_cleanly(tmp_path: Path, data: st.DataObject) -> None:
    from smokenav.datasets.importers import import_log

    seed, name = data.draw(st.sampled_from([(CARMEN, "a.clf"), (TINY, "e.dat")]))
    text = data.draw(text_mutation(seed))
    src = tmp_path / (name + (".gz" if data.draw(st.booleans()) else ""))
    raw = text.encode()
    if src.suffix == ".gz":
        raw = gzip.compress(raw) if data.draw(st.booleans()) else _bytes(gzip.compress(raw), data.draw(byte_mutation))
    src.write_bytes(raw)
    out = tmp_path / "out.bag"
    out.unlink(missing_ok=True)

    def read() -> None:
        from smokenav.datasets import open_log

        import_log(src, out)
        for _ in open_log(out):
            pass

    _clean(read, [src])


@fuzz
@given(st.data())
def test_suite_files_fail_cleanly(tmp_path: Path, data: st.DataObject) -> None:
    from smokenav.bench.suite import load_suite

    p = tmp_path / "suite.yaml"
    p.write_text(data.draw(text_mutation(SUITE)))
    _clean(lambda: load_suite(p).runs(), [p])


_ROS2: dict[str, dict[str, bytes]] = {}


def _ros2_seed(tmp: Path) -> dict[str, bytes]:
    if not _ROS2:
        from synth import write_synth_bag

        d = tmp / "seed2"
        write_synth_bag(d, scans=4, beams=11, fmt="ros2")
        _ROS2.update({f.name: f.read_bytes() for f in d.iterdir()})
    return _ROS2


@fuzz
@given(st.data())
def test_mutated_ros2_bags_fail_cleanly(tmp_path: Path, data: st.DataObject) -> None:
    from smokenav.datasets import open_log

    seed = _ros2_seed(tmp_path)
    d = tmp_path / "r2"
    d.mkdir(exist_ok=True)
    for name, raw in seed.items():
        if name == "metadata.yaml" and data.draw(st.booleans()):
            (d / name).write_text(data.draw(text_mutation(raw.decode())))
        elif name.endswith(".db3") and data.draw(st.booleans()):
            (d / name).write_bytes(_bytes(raw, data.draw(byte_mutation)))
        else:
            (d / name).write_bytes(raw)

    def read() -> None:
        for f in open_log(d):
            assert f.scan.ranges.dtype == np.float32

    _clean(read, [d])


@pytest.mark.parametrize("count", ["1e309", "-3", "twenty"])
def test_a_ros2_message_count_that_is_no_whole_number_is_named(tmp_path: Path, count: str) -> None:
    """Found by the long Hypothesis profile: ``message_count: 1e309`` in metadata.yaml (YAML's infinity) crashed
    the topic summary with an OverflowError. Now every unusable count is a LogError naming the file, the topic
    and the field."""
    import re

    from smokenav.core.errors import LogError
    from smokenav.datasets import open_log

    d = tmp_path / "r2"
    d.mkdir()
    for name, raw in _ros2_seed(tmp_path).items():
        if name == "metadata.yaml":
            text = raw.decode()
            raw = re.sub(r"(- message_count: )\d+(\n    topic_metadata:\n      name: /tf\n)", rf"\g<1>{count}\2",
                         text).encode()
            assert raw.decode() != text
        (d / name).write_bytes(raw)
    with pytest.raises(LogError) as err:
        list(open_log(d))
    msg = str(err.value)
    assert "/tf" in msg and "message_count" in msg and "\n" not in msg, msg


def test_the_text_mutations_do_reach_the_parsers_error_paths(tmp_path: Path) -> None:
    """The fuzzing is not vacuous: mutated seeds do raise our errors, and valid seeds read."""
    from smokenav.algorithms.graph import read_graph

    p = tmp_path / "g.g2o"
    p.write_text(G2O)
    assert read_graph(p).n_poses == 3
    p.write_text(G2O.replace("0.1 100", "x 100", 1))
    with pytest.raises(SmokenavError, match="line 4"):
        read_graph(p)
