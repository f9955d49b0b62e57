"""Content keys: a run is identified by what determines its result, so a re-run skips what is done.

Two keys, so a rescore never re-maps:

- the *run key* (the mapping): log identity, mapper name and resolved parameters, filters and theirs, seed,
  real-time playback, the code that maps (smokenav's version and the source of core, datasets, algorithms)
  and each plugin's own identity (its distribution and version, and a digest of its module's source, so an
  edited third-party plugin invalidates its runs as an edited built-in does);
- the *evaluation key* (the scores): the run key, the suite's metrics, the scoring code (metrics and
  ``bench/evaluate.py``) and the identities of the ground truth and relations files.

Labels name a run in a table and do not determine it: a cached row takes the current suite's labels.
The log identity is the SHA-256 of a real log file, or for a simulated log the name of its cached bag,
which already encodes the world, trial, seed, effects and a hash of the simulator.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import smokenav
from smokenav.core.fingerprint import source_digest
from smokenav.core.io import atomic_write_text, sha256_file

RESULT_PACKAGES = ("core", "datasets", "algorithms")  # the code that maps
SCORING_PACKAGES = ("metrics",)  # and bench/evaluate.py: the code that scores


def code_version() -> str:
    return source_digest(RESULT_PACKAGES)


def scoring_version() -> str:
    h = hashlib.sha256(source_digest(SCORING_PACKAGES).encode())
    h.update((Path(__file__).parent / "evaluate.py").read_bytes())
    return h.hexdigest()[:16]


def plugin_identity(kind: str, name: str) -> str:
    """Where a plugin comes from: its distribution and version, and a digest of its class's module source
    (built-ins are covered by :func:`code_version`, so they are named only)."""
    import inspect

    from smokenav.algorithms.plugins import default_registry

    try:
        cls = default_registry().load(kind, name)  # type: ignore[arg-type]
    except Exception as exc:  # noqa: BLE001 - a plugin that cannot load fails its rows; the key just says so
        return f"unloadable:{type(exc).__name__}"
    module = getattr(cls, "__module__", "") or ""
    if module.startswith("smokenav."):
        return "builtin"
    from importlib.metadata import PackageNotFoundError, version

    top = module.split(".")[0]
    try:
        dist = f"{top}=={version(top)}"
    except (PackageNotFoundError, ValueError):
        dist = top
    try:
        src = Path(inspect.getfile(cls)).read_bytes()
    except (OSError, TypeError):
        src = b""
    return f"{dist}:{hashlib.sha256(src).hexdigest()[:16]}"


def file_identity(path: Path, cache_file: Path) -> str:
    """SHA-256 of a file, cached by (path, size, mtime) in ``cache_file``."""
    st = path.stat()
    tag = f"{path.resolve()}|{st.st_size}|{st.st_mtime_ns}"
    cache: dict[str, str] = {}
    if cache_file.exists():
        try:
            cache = json.loads(cache_file.read_text())
        except (OSError, ValueError):
            cache = {}
    if tag not in cache:
        cache[tag] = sha256_file(path)
        atomic_write_text(cache_file, json.dumps(cache, indent=1, sort_keys=True))
    return cache[tag]


def run_key(log_identity: str, mapper: str, mapper_params: dict[str, Any],
            filters: list[tuple[str, dict[str, Any]]], seed: int, code: str | None = None, *,
            realtime: bool = False, plugins: tuple[str, ...] = ()) -> str:
    """The mapping's key; ``plugins`` are the :func:`plugin_identity` of the mapper and each filter."""
    body: dict[str, Any] = {"log": log_identity, "mapper": [mapper, mapper_params], "filters": filters, "seed": seed,
                            "code": code or code_version()}
    if realtime:  # a real-time playback can drop what a mapper cannot keep up with
        body["realtime"] = True
    if any(p != "builtin" for p in plugins):
        body["plugins"] = list(plugins)
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()[:20]


def eval_key(run: str, metrics: tuple[str, ...], references: tuple[str, ...], scoring: str | None = None) -> str:
    """The scores' key: the run, the metrics asked for, the scoring code and the reference files' identities."""
    body = {"run": run, "metrics": sorted(metrics), "scoring": scoring or scoring_version(),
            "references": list(references)}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:20]


def environment_summary() -> dict[str, Any]:
    return {"smokenav": smokenav.__version__, "code_version": code_version(), "pid": os.getpid()}
