"""Benchmark suites: a declarative YAML file of datasets × mappers (with parameter sets) × filter
chains × seeds, and which metrics apply.

    name: quick
    description: two-minute subset
    timeout_s: 300            # per run
    memory_limit_mb: 3000     # per run (resident memory of the worker)
    include: [other-suite]    # optional: runs of other suites (shipped names or paths)
    datasets:
      - sim:mrl-arena:1                                   # a log: bag path, dataset name, sim:... spec
      - {label: arena-real, log: "sim:mrl-arena:1+odom-random+range-noise"}
    mappers:
      - hector
      - {name: hector, label: hector-5, params: {map_levels: 5}}
    filters:                  # optional: filter chains, each run once per chain; default: no filter
      - []
      - [{name: range-limit, params: {max_range: 4.0}}]
    seeds: [0]
    metrics: [map, trajectory, relations, cpu]

Validation names the file and the entry (``quick.yaml: mappers[1]: unknown key 'parms'``).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from smokenav.core.errors import UsageError

METRICS = ("map", "trajectory", "relations", "cpu")
SUITE_KEYS = {"name", "description", "timeout_s", "memory_limit_mb", "include", "datasets", "mappers", "filters",
              "seeds", "metrics"}


class SuiteError(UsageError):
    """A suite file that does not follow the schema."""


@dataclass(frozen=True, slots=True)
class DatasetEntry:
    label: str
    log: str  # bag path, dataset name or sim:WORLD[:TRIAL[:SEED]][+EFFECT...]


@dataclass(frozen=True, slots=True)
class StageEntry:
    """A mapper or filter by registered name, with its parameter overrides."""

    name: str
    label: str
    params: tuple[tuple[str, Any], ...] = ()
    preset: str = ""

    def params_dict(self) -> dict[str, Any]:
        return dict(self.params)

    def as_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"name": self.name, "label": self.label, "params": self.params_dict()}
        if self.preset:
            d["preset"] = self.preset
        return d


@dataclass(frozen=True, slots=True)
class RunSpec:
    """One mapper (after a filter chain) on one dataset with one seed."""

    dataset: DatasetEntry
    mapper: StageEntry
    filters: tuple[StageEntry, ...]
    seed: int
    metrics: tuple[str, ...]

    @property
    def chain_label(self) -> str:
        return "+".join(f.label for f in self.filters) or "-"

    def as_dict(self) -> dict[str, Any]:
        return {"dataset": {"label": self.dataset.label, "log": self.dataset.log}, "mapper": self.mapper.as_dict(),
                "filters": [f.as_dict() for f in self.filters], "seed": self.seed, "metrics": list(self.metrics)}

    @staticmethod
    def from_dict(d: dict[str, Any]) -> RunSpec:
        def stage(x: dict[str, Any]) -> StageEntry:
            return StageEntry(x["name"], x["label"], tuple(sorted(x.get("params", {}).items())), x.get("preset", ""))

        return RunSpec(DatasetEntry(d["dataset"]["label"], d["dataset"]["log"]), stage(d["mapper"]),
                       tuple(stage(f) for f in d["filters"]), int(d["seed"]), tuple(d["metrics"]))

    def to_json(self) -> str:
        return json.dumps(self.as_dict(), sort_keys=True)


@dataclass(frozen=True, slots=True)
class Suite:
    name: str
    description: str
    datasets: tuple[DatasetEntry, ...]
    mappers: tuple[StageEntry, ...]
    filter_chains: tuple[tuple[StageEntry, ...], ...]
    seeds: tuple[int, ...]
    metrics: tuple[str, ...]
    timeout_s: float = 600.0
    memory_limit_mb: float = 4000.0
    included: tuple[Suite, ...] = field(default=())
    source: str = ""

    def runs(self) -> list[RunSpec]:
        """Every run, own and included, without duplicates, in a stable order."""
        out: list[RunSpec] = []
        seen: set[str] = set()
        for sub in self.included:
            for r in sub.runs():
                if (k := r.to_json()) not in seen:
                    seen.add(k)
                    out.append(r)
        for d in self.datasets:
            for m in self.mappers:
                for chain in self.filter_chains:
                    for s in self.seeds:
                        r = RunSpec(d, m, chain, s, self.metrics)
                        if (k := r.to_json()) not in seen:
                            seen.add(k)
                            out.append(r)
        return out


def shipped_suites() -> list[str]:
    return sorted(p.name[:-5] for p in resources.files("smokenav.bench").joinpath("suites").iterdir()
                  if p.name.endswith(".yaml"))


def _shipped_path(name: str) -> Path | None:
    p = resources.files("smokenav.bench").joinpath("suites", f"{name}.yaml")
    return Path(str(p)) if p.is_file() else None


def load_suite(ref: str | Path, _stack: tuple[str, ...] = ()) -> Suite:
    """A shipped suite by name, or a suite file by path."""
    path = Path(ref)
    if not path.exists():
        shipped = _shipped_path(str(ref))
        if shipped is None:
            raise SuiteError(f"no suite {str(ref)!r}: not a file, and the shipped suites are "
                             f"{', '.join(shipped_suites())}")
        path = shipped
    key = str(path.resolve())
    if key in _stack:
        raise SuiteError(f"{path.name}: includes itself (through {' -> '.join(Path(s).name for s in _stack)})")
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise SuiteError(f"{path}: cannot read: {str(exc).splitlines()[0]}") from None
    return parse_suite(doc, path, (*_stack, key))


def _fail(path: Path, where: str, msg: str) -> SuiteError:
    return SuiteError(f"{path.name}: {where}: {msg}" if where else f"{path.name}: {msg}")


def _stage(path: Path, where: str, item: Any) -> StageEntry:
    if isinstance(item, str):
        return StageEntry(item, item)
    if not isinstance(item, dict):
        raise _fail(path, where, f"expected a name or a mapping, got {type(item).__name__}")
    unknown = set(item) - {"name", "label", "params", "preset"}
    if unknown:
        raise _fail(path, where, f"unknown key {sorted(unknown, key=str)[0]!r} (keys: name, label, params, preset)")
    preset = item.get("preset") or ""
    if not isinstance(preset, str):
        raise _fail(path, where, "preset must be a name")
    name = item.get("name")
    if not isinstance(name, str) or not name:
        raise _fail(path, where, "needs a name")
    params = item.get("params", {}) or {}
    if not isinstance(params, dict) or not all(isinstance(k, str) for k in params):
        raise _fail(path, where, "params must be a mapping of parameter names to values")
    for k, v in params.items():
        if not isinstance(v, (int, float, str, bool)):
            raise _fail(path, f"{where}.params.{k}", f"must be a number, string or boolean, got {type(v).__name__}")
    label = item.get("label") or ((name + (f"@{preset}" if preset else "")) if not params else
                                  name + (f"@{preset}" if preset else "") + "["
                                  + ",".join(f"{k}={v}" for k, v in sorted(params.items())) + "]")
    return StageEntry(name, str(label), tuple(sorted(params.items())), preset)


def _list(path: Path, doc: dict[str, Any], key: str, default: Any = None) -> list[Any]:
    v = doc.get(key, default)
    if v is None:
        return []
    if not isinstance(v, list):
        raise _fail(path, key, f"must be a list, got {type(v).__name__}")
    return v


def parse_suite(doc: Any, path: Path, stack: tuple[str, ...] = ()) -> Suite:
    if not isinstance(doc, dict):
        raise _fail(path, "", "a suite is a mapping at the top level")
    unknown = set(doc) - SUITE_KEYS
    if unknown:
        raise _fail(path, "", f"unknown key {sorted(unknown, key=str)[0]!r} (keys: {', '.join(sorted(SUITE_KEYS))})")
    datasets = []
    for i, d in enumerate(_list(path, doc, "datasets")):
        if isinstance(d, str):
            datasets.append(DatasetEntry(d, d))
        elif isinstance(d, dict):
            bad = set(d) - {"label", "log"}
            if bad or not isinstance(d.get("log"), str):
                raise _fail(path, f"datasets[{i}]", "expected {log: ..., label: ...}" +
                            (f"; unknown key {sorted(bad, key=str)[0]!r}" if bad else ""))
            datasets.append(DatasetEntry(str(d.get("label") or d["log"]), d["log"]))
        else:
            raise _fail(path, f"datasets[{i}]", f"expected a log or a mapping, got {type(d).__name__}")
    mappers = [_stage(path, f"mappers[{i}]", m) for i, m in enumerate(_list(path, doc, "mappers"))]
    chains_raw = _list(path, doc, "filters", [[]])
    chains = []
    for i, chain in enumerate(chains_raw or [[]]):
        if not isinstance(chain, list):
            raise _fail(path, f"filters[{i}]", "each entry is a list of filters (a chain); [] means none")
        chains.append(tuple(_stage(path, f"filters[{i}][{j}]", f) for j, f in enumerate(chain)))
    seeds = _list(path, doc, "seeds", [0])
    if not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise _fail(path, "seeds", "must be a list of integers")
    metrics = _list(path, doc, "metrics", list(METRICS))
    for m in metrics:
        if m not in METRICS:
            raise _fail(path, "metrics", f"unknown metric {m!r} (metrics: {', '.join(METRICS)})")
    includes = []
    for i, inc in enumerate(_list(path, doc, "include")):
        if not isinstance(inc, str):
            raise _fail(path, f"include[{i}]", "must be a suite name or path")
        ref = path.parent / inc if (path.parent / inc).exists() else inc
        includes.append(load_suite(ref, stack))
    for key in ("timeout_s", "memory_limit_mb"):
        v = doc.get(key)
        if key in doc and (isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < float("inf")):
            raise _fail(path, key, f"must be a positive number, got {v!r}")
    if (datasets and not mappers) or (mappers and not datasets):
        raise _fail(path, "", "needs both datasets and mappers (or neither, with include)")
    if not datasets and not includes:
        raise _fail(path, "", "has no runs: give datasets and mappers, or include other suites")
    name = doc.get("name") or path.stem
    return Suite(str(name), str(doc.get("description", "")), tuple(datasets), tuple(mappers), tuple(chains),
                 tuple(seeds) or (0,), tuple(metrics), float(doc.get("timeout_s", 600.0)),
                 float(doc.get("memory_limit_mb", 4000.0)), tuple(includes), str(path))


def describe_runs(runs: Iterable[RunSpec]) -> str:
    return "\n".join(f"{r.dataset.label}  {r.mapper.label}  {r.chain_label}  seed {r.seed}" for r in runs)
