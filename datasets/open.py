"""Open any log by path or dataset name."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from smokenav.core.log import Log, LogOptions
from smokenav.core.tracks import SonarRing

from .bag_reader import open_bag
from .importers import cached_import, detect_format
from .registry import DatasetRegistry, cache_dir
from .topics import TopicConfig

if TYPE_CHECKING:
    from .sim.effects import Effect
    from .sim.sensors import RobotSensors


def open_log(
    target: str | Path,
    *,
    topics: TopicConfig = TopicConfig(),
    options: LogOptions = LogOptions(),
    registry: DatasetRegistry | None = None,
    sonar_ring: SonarRing | None = None,
) -> Log:
    """Open a bag, a CARMEN/tinySLAM file (converted once to a cached bag), a named dataset,
    or a simulated trial ``sim:WORLD[:TRIAL[:SEED]][@LASER][+EFFECT...]`` (simulated once into the cache).

    ``sonar_ring`` describes the sonar ring where the log's own (``sonar_N`` frames on /tf_static,
    else the P3-DX front ring) is not right."""
    if isinstance(target, str) and target.startswith("sim:"):
        return open_bag(simulated_log(target, cache_dir()), topics, options, sonar_ring)
    p = Path(target)
    # a bare name is a dataset unless it is a log here: a file, or a ROS 2 bag folder (a folder of the same name,
    # e.g. the data folder's own ``intel/`` when run from there, does not shadow the dataset)
    is_log_here = p.is_file() or (p / "metadata.yaml").is_file()
    if not is_log_here and isinstance(target, str) and "/" not in target:
        reg = registry or DatasetRegistry.default()
        if target in reg:
            p = reg.resolve(target).log
    kind = detect_format(p) if p.exists() else "bag"
    if kind != "bag":
        p = cached_import(p, cache_dir())
    return open_bag(p, topics, options, sonar_ring)


def simulated_log(spec: str, cache: Path) -> Path:
    """The cached bag of ``sim:WORLD[:TRIAL[:SEED]][@LASER][+EFFECT...]``, simulated if missing: the trial's own
    effects (smoke) plus each ``+EFFECT`` (``name`` or ``name:key=value,...``, as ``simulate --effect``), with the
    laser ``LASER`` of :data:`~smokenav.datasets.sim.sensors.LASER_MODELS` (default ``urg-240``). ``WORLD`` is one
    of the study's worlds or a generated ``gen-KIND-SEED``.

    The cache key includes the laser, the effects and a hash of the simulator's source, so a changed simulator
    never serves a stale log. The ground-truth map and trajectory are written beside the bag
    (``*_map.yaml``, ``*_truth.tum``).
    """
    from smokenav.datasets.sim import simulate as sim_mod

    s = _parse_simulated(spec)
    out = _simulated_path(s, cache)
    if not _complete(out):
        _publish(out, lambda target: sim_mod.write_simulation(
            sim_mod.simulate_trial(s.world, s.trial, s.effects, seed=s.seed, sensors=s.sensors), target))
    return out


def cached_simulation(spec: str, cache: Path) -> Path | None:
    """The cached bag of a ``sim:`` spec if it is complete, else None (nothing is simulated). Raises
    :class:`~smokenav.core.errors.UsageError` on a malformed spec, as :func:`simulated_log` does."""
    out = _simulated_path(_parse_simulated(spec), cache)
    return out if _complete(out) else None


@dataclass(frozen=True, slots=True)
class _SimulatedSpec:
    world: str
    trial: str
    seed: int
    laser_name: str
    effect_specs: tuple[str, ...]
    effects: tuple[Effect, ...]
    sensors: RobotSensors


def _parse_simulated(spec: str) -> _SimulatedSpec:
    from smokenav.core.errors import UsageError

    from .sim.effects import parse_effect
    from .sim.sensors import RobotSensors, laser_model
    from .sim.worlds import scenario

    base, *effect_specs = spec.split("+")
    base, _, laser_name = base.partition("@")
    parts = base.split(":")[1:]
    if not parts or len(parts) > 3 or not parts[0]:
        raise UsageError(f"{spec!r}: use sim:WORLD[:TRIAL[:SEED]][@LASER][+EFFECT...]")
    world = parts[0]
    trial = scenario(world).trial(parts[1] if len(parts) > 1 and parts[1] else None).name
    try:
        seed = int(parts[2]) if len(parts) > 2 else 0
    except ValueError:
        raise UsageError(f"{spec!r}: the seed must be an integer") from None
    sensors = RobotSensors()
    if laser_name:
        sensors = replace(sensors, laser=laser_model(laser_name))
    effects = tuple(parse_effect(e) for e in effect_specs)  # validates before anything is simulated
    return _SimulatedSpec(world, trial, seed, laser_name, tuple(effect_specs), effects, sensors)


def _simulated_path(s: _SimulatedSpec, cache: Path) -> Path:
    import hashlib

    from smokenav.datasets.sim import simulate as sim_mod

    src = Path(sim_mod.__file__).parent
    h = hashlib.sha256(b"".join(f.read_bytes() for f in sorted(src.glob("*.py"))))
    h.update("+".join(s.effect_specs).encode())
    code = h.hexdigest()[:12]
    tag = f"_fx{len(s.effects)}" if s.effects else ""
    lz = f"_{s.laser_name}" if s.laser_name else ""
    return cache / "sim" / f"{s.world}_{s.trial}_s{s.seed}{lz}{tag}_{code}.bag"


def _complete(bag: Path) -> bool:
    m, t = simulation_truth(bag)
    return bag.is_file() and m.is_file() and t.is_file()


def _publish(out: Path, write: Callable[[Path], object]) -> None:
    """Simulate into a private folder beside ``out`` and move the files into place, the bag last: a bag in the
    cache means its map and truth are complete, and an interrupted simulation leaves no bag. A lock per log
    makes concurrent callers (bench workers, parallel tests) simulate it once, the others waiting for it."""
    import fcntl
    import shutil
    import tempfile

    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_name(f".{out.name}.lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if _complete(out):
            return
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.stem}.", dir=out.parent))
        try:
            write(tmp / out.name)
            for f in sorted(tmp.iterdir()):
                if f.name != out.name:
                    f.replace(out.parent / f.name)
            (tmp / out.name).replace(out)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


def simulation_truth(bag: Path) -> tuple[Path, Path]:
    """The ground-truth map YAML and TUM trajectory written beside a simulated bag."""
    stem = bag.with_suffix("")
    return Path(f"{stem}_map.yaml"), Path(f"{stem}_truth.tum")
