"""``smokenav diagnose``: a log against its simulated twin, from inputs to ``diagnosis.json``.

The JSON object (``DIR/diagnosis.json``, and one line on stdout with ``--json``) is schema
``smokenav.diagnosis`` version :data:`SCHEMA_VERSION`; ``docs/diagnosis-schema.md`` documents every key.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from smokenav.datasets.sim.effects import Effect, parse_effect
from smokenav.datasets.sim.gridworld import GridWorld
from smokenav.datasets.sim.simulate import SimLog, to_log
from smokenav.metrics.relations import RelationNoise, relation_noise, with_noise

from smokenav.core.errors import SmokenavError
from smokenav.core.log import Log
from smokenav.core.trajectory import Trajectory2D

from .gap import MapperGap, mapper_gaps, run
from .handeye import HandEye, hand_eye
from .reference import CANDIDATES, Reference, resolve
from .select import EffectSet, select
from .twin import build_twin
from .verdict import edge_warning, verdict
from .where import STAMP_STATISTICS, Restate, Where, odometry_against, where
from .which import Ranked, rank

SCHEMA = "smokenav.diagnosis"
SCHEMA_VERSION = 1
DEFAULT_MAPPERS = ("gmapping", "karto")


@dataclass(frozen=True, eq=False)
class Diagnosis:
    log: Log
    reference: Reference
    where: Where
    gaps: tuple[MapperGap, ...]
    verdict: tuple[str, ...]
    seed: int
    effects: tuple[Ranked, ...] = ()
    gaps_after_top: tuple[MapperGap, ...] = ()
    effect_set: EffectSet | None = None  # the selected set of effects (None: no candidate explained anything)
    gaps_after_all: tuple[MapperGap, ...] = ()
    relation_noise: RelationNoise | None = None  # the relations file's own error, given to the twin's relations
    hand_eye: HandEye | None = None  # without ground truth: the estimate's base frame against the odometry's

    def as_dict(self) -> dict[str, Any]:
        w = self.where
        ranked = w.stage_scores()
        stages = []
        for name, score, sig in ranked:
            ss = sorted((s for s in w.statistics if s.stage == name), key=lambda s: -s.score)
            stages.append({"name": name, "significant": sig, "score": _f(score),
                           "statistics": [s.as_dict() for s in ss]})
        ref = self.reference
        est = ref.estimate
        g = self.log.geometry
        fid = w.pair.fidelity
        mc = w.mount_compensated
        return {
            "schema": SCHEMA, "version": SCHEMA_VERSION,
            "log": {"path": str(self.log.path) if self.log.path else None, "sha256": self.log.sha256,
                    "format": self.log.format, "scans": len(self.log), "duration_s": _f(self.log.duration_s),
                    "laser": {"beams": g.beams, "angle_min": g.angle_min, "angle_increment": g.angle_increment,
                              "range_min": g.range_min, "range_max": g.range_max,
                              "time_increment": g.time_increment},
                    "no_return": self.log.no_return.convention},
            "reference": {
                "world": ref.world_source, "path": ref.path_source,
                "world_kind": "grid" if isinstance(ref.world, GridWorld) else "segments",
                "estimate": None if est is None else {
                    "mapper": est.mapper, "consistency": {k: _f(v) for k, v in est.consistency.items()},
                    "disagreement_m": _f(est.disagreement_m)},
                "hand_eye": None if self.hand_eye is None else {
                    "offset": [self.hand_eye.offset.x, self.hand_eye.offset.y, self.hand_eye.offset.theta],
                    "corrected": self.hand_eye.significant,
                    "statistics": [s.as_dict() for s in self.hand_eye.statistics]}},
            "twin": {"scans": w.coverage.scans, "scans_outside_path": w.coverage.scans_outside,
                     "lag_compensated_s": _f(w.lag_compensated_s),
                     "mount_compensated": None if mc is None else [mc.x, mc.y, mc.theta],
                     "pose_refinement_rms": None if w.refinement is None else
                     {"m": w.refinement[0], "rad": w.refinement[1]},
                     "fidelity": {"range_m": fid.range_m, "noise_m": fid.noise_m, "rate": fid.rate,
                                  "edge_rate": fid.edge_rate}},
            "stages": stages,
            "gap": {m.mapper: {**m.as_dict(), **self._after(m)} for m in self.gaps},
            "relations_noise": None if self.relation_noise is None else self.relation_noise.as_dict(),
            "effects": [r.as_dict() for r in self.effects],
            "effect_set": None if self.effect_set is None else self.effect_set.as_dict(),
            "environment_hotspots": w.heatmap.hotspots(),
            "verdict": list(self.verdict),
            "seed": self.seed,
        }


    def _after(self, before: MapperGap) -> dict[str, Any]:
        """The gap once the top effect, and once the selected set, is simulated in the twin, and the share of it
        closed: 1 - |gap after| / |gap before|."""
        out: dict[str, Any] = {}
        for tag, gaps in (("top", self.gaps_after_top), ("all", self.gaps_after_all)):
            after = next((g for g in gaps if g.mapper == before.mapper), None)
            if after is None or after.metric != before.metric or not math.isfinite(before.gap):
                out.update({f"after_{tag}": None, f"closed_{tag}": None})
                continue
            a = before.log - after.twin
            out.update({f"after_{tag}": _f(a), f"closed_{tag}": _f(1.0 - abs(a) / abs(before.gap))
                        if before.gap else None})
        return out


def _f(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _relation_draws(rel: Any, noise: RelationNoise | None, seed: int) -> Any:
    """(N, 3) perturbations of the twin's relations, one per relation of ``rel`` (zero without a noise estimate):
    the relations file's own error (:class:`~smokenav.metrics.relations.RelationNoise`), drawn once so that every
    twin is scored against the same perturbed relations (common random numbers)."""
    import numpy as np

    if noise is None:
        return np.zeros((len(rel), 3))
    rng = np.random.default_rng(np.random.SeedSequence([seed, *b"relation-noise"]))
    return rng.normal(0.0, 1.0, (len(rel), 3)) * np.array([noise.sigma_xy, noise.sigma_xy, noise.sigma_rot])


def _relations_along(path: Any, rel: Any, draws: Any) -> Any:
    """The relations of ``rel``'s stamp pairs as ``path`` (the twin's truth) has them, perturbed by ``draws``."""
    from smokenav.datasets.relations import Relations

    from smokenav.core.geometry import se2_between
    from smokenav.core.tracks import PoseTrack

    tr = PoseTrack(path.stamps_ns, path.poses, "map")
    a, ok1, _ = tr.interpolate(rel.t1_ns)
    b, ok2, _ = tr.interpolate(rel.t2_ns)
    ok = ok1 & ok2
    return with_noise(Relations(rel.t1_ns[ok], rel.t2_ns[ok], se2_between(a[ok], b[ok])), draws[ok])


def _relations_on(path: Any, rel: Any, draws: Any) -> Any:
    """``rel``'s stamp pairs moved to the nearest stamps of ``path`` (a twin's truth at its own scans), with the
    relations that path has between them: a twin on its own scan clock (an effect on the clock) has none of the
    log's stamps, and its mapper's trajectory can only be scored at its own."""
    import numpy as np
    from smokenav.datasets.relations import Relations

    from smokenav.core.geometry import se2_between

    s = path.stamps_ns

    def nearest(t: Any) -> Any:
        i = np.clip(np.searchsorted(s, t), 1, s.size - 1)
        return np.where(np.abs(s[i - 1] - t) <= np.abs(s[i] - t), i - 1, i)

    inside = (rel.t1_ns >= s[0]) & (rel.t2_ns <= s[-1])
    i1, i2 = nearest(rel.t1_ns[inside]), nearest(rel.t2_ns[inside])
    keep = i1 != i2
    i1, i2 = i1[keep], i2[keep]
    return with_noise(Relations(s[i1], s[i2], se2_between(path.poses[i1], path.poses[i2])), draws[inside][keep])


def _with_estimate_spread(log: Log, w: Where, ref: Reference, seed: int, say: Callable[[str], None]) -> Where:
    """Measure the log once more against the second most consistent estimate; how far each difference moves is
    its ``spread`` (the uncertainty that estimating the ground truth adds). Odometry is left out: it is scored
    against each estimate's own run on its twin, which only the first has."""
    est = ref.estimate
    assert est is not None
    second = sorted(est.consistency, key=lambda n: -est.consistency[n])[1]
    r = est.runs[second]
    say(f"where, against the {second} estimate")
    path, _ = _without_hand_eye(log, r.output.trajectory, seed)  # as the first estimate's path was
    w2 = where(log, GridWorld(f"estimate-{second}", r.output.grid), path, seed=seed, calibrate=False, refine=True)
    other = {(s.stage, s.name): s for s in w2.statistics}
    stats = tuple(replace(s, spread=math.hypot(s.spread, s.difference - other[(s.stage, s.name)].difference))
                  if s.stage != "odometry" and s.name not in STAMP_STATISTICS and (s.stage, s.name) in other
                  and math.isfinite(other[(s.stage, s.name)].difference) else s for s in w.statistics)
    return replace(w, statistics=stats)


def _without_hand_eye(log: Log, path: Trajectory2D, seed: int) -> tuple[Trajectory2D, HandEye | None]:
    """An estimated base path with a significant hand-eye offset against the log's odometry taken out
    (:mod:`.handeye`: the laser is mounted elsewhere than the log says), and the fit (None: no odometry, or
    too short a path to fit)."""
    if log.odometry is None:
        return path, None
    odo, ok, _ = log.odometry.interpolate(path.stamps_ns,
                                          max_extrapolation_ns=int(log.options.max_odom_extrapolation_s * 1e9))
    he = hand_eye(path.poses, odo, ok, seed)
    if he is None or not he.significant:
        return path, he
    return Trajectory2D(path.stamps_ns, he.corrected(path.poses), path.frame_id), he


def _as_the_log(mapper: str, on_twin: Trajectory2D, seed: int) -> Restate:
    """Without ground truth the log's odometry is scored against the estimating mapper's path on it, and the
    twin's against that mapper's path on the twin (``on_twin``). An effected twin is scored the same way:
    against the mapper's path on it. An effect that makes the mapper's path worse (range noise, a mount offset)
    then shows in the odometry statistics of its twin as it did in the log's, rather than leaving them to an
    odometry effect (measured against its true path, a range-noise twin's odometry is perfect)."""

    def restate(effected: SimLog, w2: Where) -> Where:
        elog = to_log(effected)
        try:
            est = run(elog, mapper, seed).output.trajectory
        except SmokenavError:  # the mapper failed on this twin: its odometry is scored against its true path
            return w2
        est, he = _without_hand_eye(elog, est, seed)  # as the log's estimate was
        o, detail = odometry_against(elog, w2.twin, on_twin, seed, lag_s=w2.lag_compensated_s, reference=est)
        return replace(w2, statistics=tuple(s for s in w2.statistics if s.stage != "odometry") + tuple(o)
                       + (he.statistics if he is not None else ()), odometry=detail)

    return restate


def diagnose(log: Log, *, world: str | None = None, map_yaml: Path | None = None, truth: Path | None = None,
             mappers: Sequence[str] = DEFAULT_MAPPERS, relations: Path | None = None, seed: int = 0,
             progress: Callable[[str], None] | None = None, candidates: Sequence[str] = CANDIDATES,
             given_effects: Sequence[str] = (), refine_top: int = 1) -> Diagnosis:
    """Diagnose ``log`` against a world (``world`` or ``map_yaml``) and path (``truth``, else the log's ground
    truth), estimating what is missing with the most self-consistent of ``candidates``.

    With ``given_effects`` (catalogue specs, e.g. fitted on another part of the same log) nothing is fitted:
    the gaps after the top effect and after all of them are those of a twin carrying the given effects, the
    out-of-sample test of a diagnosis. ``refine_top`` leading effects are refined by simulation
    (:mod:`.refine`); 0 keeps the direct estimates (minutes faster, less exact on biased statistics)."""
    say = progress or (lambda _s: None)
    rel = None
    rnoise = None
    if relations is not None:
        from smokenav.datasets.relations import read_relations

        rel = read_relations(relations)  # read first: a bad file fails before the long work
        rnoise = relation_noise(rel)
    draws = _relation_draws(rel, rnoise, seed) if rel is not None else None
    ref = resolve(log, world=world, map_yaml=map_yaml, truth=truth,
                  candidates=tuple(dict.fromkeys(candidates)), seed=seed, say=say)
    estimated = ref.path_source.startswith("estimate:")
    he: HandEye | None = None
    if estimated:  # the estimate's base frame is where the published mount puts it: checked against the wheels
        path, he = _without_hand_eye(log, ref.path, seed)
        if path is not ref.path:
            say("the estimated path corrected for its hand-eye offset")
            ref = replace(ref, path=path)
    w = where(log, ref.world, ref.path, seed=seed, progress=say, refine=estimated)
    twin_log = to_log(w.twin)
    twin_rel = None
    if rel is not None:
        twin_rel = _relations_along(w.twin.truth, rel, draws)
    truth_traj = None if ref.path_source.startswith("estimate:") else ref.path
    twin_runs: dict[str, Any] = {}
    runs = ref.estimate.runs if ref.estimate is not None else None
    gaps = mapper_gaps(mappers, log, twin_log, truth_traj if truth_traj is not None else ref.path, w.twin.truth,
                       ref.world_map, w.twin.world.ground_truth_map() if isinstance(w.twin.world, GridWorld)
                       else w.twin.world.ground_truth_map(0.05), rel, twin_rel, seed, runs, say,
                       prefer=("relations_m", "ate_m", "knn_cells") if truth_traj is None else
                       ("ate_m", "relations_m", "knn_cells"), twin_runs=twin_runs)
    restate: Restate | None = None
    if ref.estimate is not None:
        # the reference is an estimate: give the twin's odometry the same mapper's errors (its run on the twin)
        est_twin = twin_runs.get(ref.estimate.mapper) or run(twin_log, ref.estimate.mapper, seed)
        # the estimate is on the scans' clock: a significant lag is taken out of the odometry's comparison with it
        o_stats, o_detail = odometry_against(log, w.twin, est_twin.output.trajectory, seed, twin_log,
                                             lag_s=w.lag_compensated_s)
        w = replace(w, statistics=tuple(s for s in w.statistics if s.stage != "odometry") + tuple(o_stats)
                    + (he.statistics if he is not None else ()), odometry=o_detail)
        restate = _as_the_log(ref.estimate.mapper, est_twin.output.trajectory, seed)
    if ref.estimate is not None and len(ref.estimate.consistency) > 1:
        w = _with_estimate_spread(log, w, ref, seed, say)
    ranked = w.stage_scores()
    effects: tuple[Ranked, ...] = ()
    if not given_effects:
        say("which effect")
        effects = tuple(rank(log, ref.world, ref.path, w, seed, say, refine_top=refine_top, restate=restate))
    after: list[MapperGap] = []
    after_all: list[MapperGap] = []
    chosen: EffectSet | None = None
    lines = list(verdict(w.statistics, ranked))
    if he is not None and he.significant:
        o = he.offset
        lines.insert(0, f"hand-eye: the estimated path moves as a differential-drive base cannot, its base frame "
                        f"{o.x:+.3f} m, {o.y:+.3f} m, {o.theta:+.4f} rad off the odometry's (a laser mounted elsewhere "
                        f"than the log says does this); taken out of the path before the twin was built")
    prefer = ("relations_m", "ate_m", "knn_cells") if truth_traj is None else ("ate_m", "relations_m", "knn_cells")

    def rerun(effects: Sequence[Effect]) -> list[MapperGap]:
        say(f"mappers on the twin with {' + '.join(e.NAME for e in effects)}")
        effected, _ = build_twin(log, ref.world, ref.path, tuple(effects), seed=seed + 1)
        return mapper_gaps(mappers, log, to_log(effected), truth_traj if truth_traj is not None else ref.path,
                           effected.truth, ref.world_map, None, rel,
                           _relations_on(effected.truth, rel, draws) if rel is not None else None, seed, runs, None,
                           prefer=prefer)

    if effects and effects[0].share > 0:
        top = effects[0]
        lines.append(f"which: {top.candidate.spec} explains {top.share:.0%} of the discrepancy"
                     + edge_warning(top.candidate.params, top.candidate.on_bound))
        say("a set of effects")
        chosen = select(log, ref.world, ref.path, w, effects, seed, say, restate=restate)
        if len(chosen.members) > 1:
            lines.append("together: " + " + ".join(chosen.specs) + f" explain {chosen.share:.0%} (Shapley: "
                         + ", ".join(f"{c.name} {v / chosen.discrepancy_before:.0%}"
                                     for c, v in zip(chosen.members, chosen.shapley, strict=True)) + ")")
        if mappers:
            after = rerun([top.candidate.effect()])
            after_all = rerun([m.effect() for m in chosen.members]) if len(chosen.members) > 1 else after
    elif given_effects:
        lines.append("given: " + " + ".join(given_effects) + " (not fitted on this log)")
        if mappers:
            after = rerun([parse_effect(given_effects[0])])
            after_all = rerun([parse_effect(g) for g in given_effects]) if len(given_effects) > 1 else after
    if rnoise is not None:
        lines.append(f"relations: the file's own error (from {rnoise.triangles} triangles) is {rnoise.sigma_xy:.3g} m "
                     f"and {rnoise.sigma_rot:.3g} rad per axis; the twin's relations carry it")
    return Diagnosis(log, ref, w, tuple(gaps), tuple(lines), seed, effects, tuple(after), chosen, tuple(after_all),
                     rnoise, he)
