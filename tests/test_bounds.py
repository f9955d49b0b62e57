"""A named effect whose fit ended on the edge of a parameter's plausible range is flagged, and said so."""

from __future__ import annotations

import math

import pytest
from smokenav.diagnose.bounds import EDGE_SHARE, bound, clip_interval, on_bound
from smokenav.diagnose.verdict import edge_warning
from smokenav.diagnose.which import Candidate, Ranked


@pytest.mark.parametrize(("params", "edges"), [
    ({"Ed": 0.9429, "Eb": 0.5}, ("Eb",)),  # stop 35's blind mount-offset case, blamed on the wheels
    ({"Ed": 2.0, "Eb": 1.0}, ("Ed",)),
    ({"scale": 0.5 + 0.5 * EDGE_SHARE * 1.5}, ("scale",)),  # the solver stops a hair inside the edge
    ({"scale": 0.52}, ()),
    ({"p": 1.0, "p_grazing": 0.6}, ("p",)),
    ({"p": 0.0, "p_grazing": 0.0}, ()),  # a probability of zero: that component is absent, a valid answer
    ({"sigma0": 0.0, "sigma1": 0.0097}, ()),
    ({"a1": 0.0, "a2": 0.01, "a3": 0.0, "a4": 0.0}, ()),
    ({"s": 0.27, "x": -1e6}, ()),  # unbounded parameters never end on an edge
])
def test_a_parameter_on_an_edge_of_its_range_is_flagged_unless_the_edge_means_absent(
        params: dict[str, float], edges: tuple[str, ...]) -> None:
    assert on_bound(params) == edges


def test_an_interval_is_cut_to_the_parameters_range() -> None:
    assert clip_interval("Eb", 0.31, 0.69) == (0.5, 0.69)
    assert clip_interval("p", -0.2, 1.3) == (0.0, 1.0)
    assert clip_interval("s", -0.2, 0.3) == (-0.2, 0.3)
    assert bound("s") == (-math.inf, math.inf)


def test_the_named_effect_carries_its_edges_into_the_json_and_the_verdict_line() -> None:
    c = Candidate("odom-systematic", {"Ed": 0.9429, "Eb": 0.5}, {"Ed": (0.9, 1.0), "Eb": (0.5, 0.6)},
                  ("heading drift",))
    r = Ranked(c, 10.0, 1.1)
    assert r.as_dict()["on_bound"] == ["Eb"]
    line = edge_warning(c.params, c.on_bound)
    assert "Eb = 0.5" in line and "Ed" not in line
    inside = Candidate("odom-systematic", {"Ed": 0.9934, "Eb": 1.0277}, {}, ("heading drift",))
    assert Ranked(inside, 10.0, 0.1).as_dict()["on_bound"] == []
    assert edge_warning(inside.params, inside.on_bound) == ""
