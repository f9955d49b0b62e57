"""``smokenav report``: the bench results as the SmokeNav study's tables and figures.

Writes ``report.md`` and a self-contained ``index.html`` (figures embedded), plus every table as CSV
and LaTeX under ``tables/`` and every figure as PNG under ``figures/``.
"""

from __future__ import annotations

import base64
import html
import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from smokenav.core.io import atomic_write_text

from . import figures
from .paired import paired
from .published import RELATIONS_TRANS_M, STUDY_CPU_LOAD, STUDY_KNN_CELLS


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, (float, np.floating)):
        return f"{v:.{digits}f}"
    return str(v)


def _markdown(df: pd.DataFrame) -> str:
    cols = [str(df.index.name or "")] + [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for idx, row in df.iterrows():
        lines.append("| " + " | ".join([str(idx)] + [_fmt(v) if not isinstance(v, str) else v for v in row]) + " |")
    return "\n".join(lines)


class _Report:
    def __init__(self, out: Path) -> None:
        self.out = out
        self.md: list[str] = []
        self.html: list[str] = []

    def heading(self, text: str, level: int = 2) -> None:
        self.md.append(f"\n{'#' * level} {text}\n")
        self.html.append(f"<h{level}>{html.escape(text)}</h{level}>")

    def para(self, text: str) -> None:
        self.md.append(text + "\n")
        self.html.append(f"<p>{html.escape(text)}</p>")

    def table(self, name: str, df: pd.DataFrame, caption: str) -> None:
        tdir = self.out / "tables"
        tdir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(tdir / f"{name}.csv", df.to_csv())
        shown = df.map(lambda v: _fmt(v) if not isinstance(v, str) else v)
        atomic_write_text(tdir / f"{name}.tex", shown.to_latex(caption=caption, label=f"tab:{name}", escape=True))
        self.md.append(f"*{caption}*\n\n" + _markdown(df) + "\n")
        self.html.append(f"<figure><figcaption>{html.escape(caption)}</figcaption>"
                         + shown.to_html(classes="t", border=0, na_rep="–") + "</figure>")

    def figure(self, path: Path, caption: str) -> None:
        rel = path.relative_to(self.out)
        self.md.append(f"![{caption}]({rel.as_posix()})\n")
        data = base64.b64encode(path.read_bytes()).decode()
        self.html.append(f'<figure class="f"><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
                         f"<figcaption>{html.escape(caption)}</figcaption></figure>")

    def raw_html(self, text: str, md: str = "") -> None:
        self.html.append(text)
        if md:
            self.md.append(md)


CSS = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}"
       "table.t{border-collapse:collapse;font-size:0.85em;margin:0.5em 0}"
       "table.t td,table.t th{border:1px solid #ccc;padding:2px 6px;text-align:right}"
       "figure.f{display:inline-block;margin:0.5em;vertical-align:top}figure.f img{max-width:560px}"
       "figcaption{font-size:0.85em;color:#555}details{margin:0.3em 0}pre{font-size:0.8em}")


def _pivot(ok: pd.DataFrame, value: str) -> pd.DataFrame:
    if value not in ok:  # the suite did not ask for this metric
        return pd.DataFrame()
    d = ok.dropna(subset=[value])
    if d.empty:
        return pd.DataFrame()
    return d.pivot_table(index="dataset", columns="mapper", values=value, aggfunc="mean", sort=False)


def _cells(ok: pd.DataFrame, col: str) -> pd.Series | None:
    """Per dataset, the cell size in ``col`` (m), or None when the results predate it."""
    if col not in ok or ok[col].isna().all():
        return None
    return ok.groupby("dataset", sort=False)[col].first()


def _world_cell(ok: pd.DataFrame, world: str) -> float | None:
    """The ground-truth cell (m) of the datasets simulated in ``world`` (sim:WORLD...), if all agree."""
    if "gt_cell_m" not in ok or "log" not in ok:
        return None
    cells = {round(float(c), 6) for lg, c in zip(ok["log"].astype(str), ok["gt_cell_m"], strict=True)
             if lg.startswith(f"sim:{world}") and pd.notna(c)}
    return cells.pop() if len(cells) == 1 else None


def write_report(results: Path, out: Path) -> Path:
    results, out = Path(results), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = pd.read_csv(results / "results.csv")
    suite = json.loads((results / "suite.json").read_text())
    bench = json.loads((results / "bench.json").read_text()) if (results / "bench.json").exists() else {}
    for col in ("status", "mapper", "dataset"):
        if col not in table:
            table[col] = ""
    # a suite without some metric (e.g. no map) has no column for it: the sections that need it stay empty
    for col in ("knn_error_cells", "reverse_error_cells", "ate_rmse_m", "rel_trans_mean", "gt_cell_m", "map_cell_m"):
        if col not in table:
            table[col] = float("nan")
    if "filters" not in table:
        table["filters"] = "-"
    # a mapper behind a filter chain is another setup: never averaged with the bare mapper
    table["mapper_label"] = table["mapper"]
    table["mapper"] = [m if str(f) in ("-", "", "nan") else f"{f} → {m}"
                       for m, f in zip(table["mapper"], table["filters"], strict=True)]
    ok = table[table["status"] == "ok"].copy()
    r = _Report(out)
    r.heading(f"smokenav bench report: suite {suite['name']}", 1)
    counts = table["status"].value_counts().to_dict()
    r.para(f"{suite.get('description', '')}")
    r.para(f"{len(table)} runs: {counts.get('ok', 0)} ok, {counts.get('failed', 0)} failed, {counts.get('skipped', 0)} "
           f"skipped. Code version {suite.get('code_version')}; bench wall time of the last invocation "
           f"{bench.get('wall_s', float('nan')):.0f} s for {bench.get('ran', 0)} runs.")
    if bench.get("not_run"):
        r.para(f"**Partial: {bench['not_run']} of the suite's {bench.get('runs')} runs have no result yet** (the bench "
               "was interrupted); every figure below is over the runs that finished. Run the bench again to resume.")

    _warnings_section(r, table)

    # --- maps: the study's Tables 4.1-4.3 ---------------------------------
    knn = _pivot(ok, "knn_error_cells")
    if not knn.empty:
        r.heading("Map error (kNN, ground-truth cells)")
        r.para("The study's metric: for every occupied ground-truth cell, the distance to the nearest occupied cell "
               "of the aligned map, averaged, in ground-truth cells. The map's occupied cells are resampled to the "
               "ground-truth grid by their centres, so a map coarser than the ground truth scores about a quarter "
               "of the cell ratio even when perfect (0.05 m on 0.01 m: 2.6 cells). Each world's ground-truth cell "
               "is in the first column. The kNN error never penalises spurious walls, so the reverse error (map "
               "to ground truth) follows.")
        cell = _cells(ok, "gt_cell_m")
        mcell = _cells(ok, "map_cell_m")
        if cell is not None:
            knn.insert(0, "ground-truth cell (m)", cell.reindex(knn.index))
        r.table("knn_error", knn, "kNN map error (cells), mean over seeds")
        if mcell is not None:
            mc = ok.pivot_table(index="dataset", columns="mapper", values="map_cell_m", aggfunc="first", sort=False)
            r.table("map_cell", mc, "each run's map cell (m)")
        conv = ok.dropna(subset=["knn_error_cells"])
        bad = conv[conv.get("map_converged", True).astype(str).str.lower() != "true"]
        if len(bad):
            runs = Counter(f"{a} on {b}" for a, b in zip(bad["mapper"], bad["dataset"], strict=True))
            r.para("Alignment did not converge for: " + "; ".join(k + (f" ({n} runs)" if n > 1 else "")
                                                                  for k, n in runs.items())
                   + " (their map error is an upper bound of little meaning).")
        rev = _pivot(ok, "reverse_error_cells")
        if cell is not None:
            rev.insert(0, "ground-truth cell (m)", cell.reindex(rev.index))
        r.table("reverse_error", rev, "reverse map error (cells): map → ground truth")
        if "align_disagreement_m" in conv:
            dis = conv[conv["align_disagree"].astype(str).str.lower() == "true"]
            r.para("Two alignments are computed for every map: the robust point fit (the figures above) and the "
                   "study's intensity-based registration of the binarised images from the known start. "
                   + (f"They disagree by more than a cell (the coarser grid's) on {len(dis)} of {len(conv)} maps:"
                      if len(dis) else f"They agree within a cell on all {len(conv)} maps."))
            if len(dis):
                t = dis[["dataset", "mapper", "seed", "align_disagreement_m", "knn_error_cells",
                         "knn_error_cells_intensity"]].copy()
                t.index = range(1, len(t) + 1)
                t.index.name = "#"
                r.table("alignment_disagreement", t, "maps whose two alignments disagree: mean displacement of the "
                        "map's cells between them (m), and the kNN error under each")
        # the study's figures are in 0.01 m cells: printed only beside worlds whose ground truth is at 0.01 m
        pub = pd.DataFrame(STUDY_KNN_CELLS).T
        same = [w for w in pub.index if _world_cell(ok, str(w)) == 0.01]
        if same:
            pub = pub.loc[same]
            pub.index.name = "world (study, Stage)"
            r.table("study_knn_published", pub, "published: the SmokeNav study's kNN error in Stage (cells at 0.01 m)")
        else:
            r.para("The study's published kNN figures are in 0.01 m cells; no world here has its ground truth at "
                   "0.01 m, so they are not printed beside ours.")
    ate = _pivot(ok, "ate_rmse_m")
    if not ate.empty:
        r.table("ate_rmse", ate, "absolute trajectory error, RMSE after rigid alignment (m)")
        _robustness_section(r, ok)

    # --- relations on the real logs, next to the published figures ---------
    if "rel_trans_mean" in ok:
        rel = ok.dropna(subset=["rel_trans_mean"])
        if len(rel):
            r.heading("Relations error on the real logs (Kümmerle et al. 2009)")
            cells = rel.assign(v=[f"{m:.3f} ± {s:.3f}" for m, s in zip(rel["rel_trans_mean"], rel["rel_trans_std"], strict=True)])
            tab = cells.pivot_table(index="dataset", columns="mapper", values="v", aggfunc="first", sort=False)
            for ds in tab.index:
                for method, (m, s) in RELATIONS_TRANS_M.get(str(ds), {}).items():
                    tab.loc[ds, f"published: {method}"] = f"{m:.3f} ± {s:.3f}"
            r.table("relations_trans", tab, "absolute translational relations error, mean ± std (m)")
            rot = _pivot(rel, "rel_rot_mean_deg")
            r.table("relations_rot", rot, "absolute rotational relations error, mean (deg)")

    # --- CPU load: the study's Table IV ----------------------------------
    loads: dict[str, list[np.ndarray]] = {}
    series: dict[str, dict[str, pd.DataFrame]] = {}
    for _, row in ok.iterrows():
        f = results / "runs" / str(row["key"]) / "cpu_load.csv"
        if f.exists():
            df = pd.read_csv(f)
            loads.setdefault(str(row["mapper"]), []).append(df["load_pct"].to_numpy())
            series.setdefault(str(row["dataset"]), {})[str(row["mapper"])] = df
    if loads:
        r.heading("CPU load at real-time playback (% of one core), as the study's Table IV")
        r.para("As the study's Table IV: over 1 s windows of log time, the CPU time the mapper spent on the scans "
               "of the window divided by the window, pooled over every run of the mapper. Measured per scan in an "
               "isolated worker on this machine; playing the logs in real time (--realtime) gives the same series.")
        rows = {m: {"mean": float(np.concatenate(v).mean()), "median": float(np.median(np.concatenate(v))),
                    "std": float(np.concatenate(v).std()), "windows": int(sum(len(x) for x in v))}
                for m, v in sorted(loads.items())}
        cpu = pd.DataFrame(rows).T
        cpu.index.name = "mapper"
        r.table("cpu_load", cpu, "CPU load, % of one core: mean, median, std over all windows")
        pub = pd.DataFrame(STUDY_CPU_LOAD, index=["mean", "median", "std"]).T
        pub.index.name = "mapper (study, i7-3630QM)"
        r.table("cpu_load_published", pub, "published: the SmokeNav study's CPU load (% of an i7-3630QM)")
    _study_section(r, ok, cpu if loads else None)
    thr = ok[["dataset", "mapper", "scans", "cpu_ms_per_scan_mean", "realtime_factor", "peak_rss_mb"]].copy() \
        if "cpu_ms_per_scan_mean" in ok else pd.DataFrame()
    if len(thr):
        thr = thr.set_index(["dataset", "mapper"])
        thr.index = [f"{a} / {b}" for a, b in thr.index]
        thr.index.name = "dataset / mapper"
        r.table("throughput", thr, "throughput and memory: CPU ms per scan, real-time factor, peak RSS (MB)")
    _growth_section(r, ok, results, out / "figures")

    # --- figures --------------------------------------------------------------
    fig_dir = out / "figures"
    shown = 0
    if "gt_map" in ok:
        r.heading("Maps over ground truth (map as occupancy, ground-truth walls red)")
        scored = ok.dropna(subset=["knn_error_cells"])
        # one map per dataset and mapper (its first seed), so that every trial is shown before any is repeated
        first = scored.sort_values("seed", kind="stable").drop_duplicates(["dataset", "mapper"]) \
            if "seed" in scored else scored
        for _, row in first.loc[[i for i in scored.index if i in first.index]].iterrows():
            gt = row.get("gt_map")
            if isinstance(gt, str) and gt and Path(gt).exists() and shown < 120:
                p = figures.map_over_ground_truth(results / "runs" / str(row["key"]), Path(gt), row,
                                                  fig_dir / f"map_{row['key']}.png")
                r.figure(p, f"{row['mapper']} on {row['dataset']} (seed {row.get('seed', 0)})")
                shown += 1
    if series:
        r.heading("CPU load over log time")
        for i, (ds, per) in enumerate(series.items()):
            r.figure(figures.cpu_load_over_time(per, ds, fig_dir / f"cpu_{i:03d}.png"), f"CPU load: {ds}")
    r.heading("Trajectories")
    for i, (ds, grp) in enumerate(ok.groupby("dataset", sort=False)):
        runs = {str(m): results / "runs" / str(k) for m, k in zip(grp["mapper"], grp["key"], strict=True)}
        truth = next((Path(t) for t in grp.get("gt_truth", pd.Series(dtype=str)) if isinstance(t, str) and t), None)
        r.figure(figures.trajectories(runs, truth, str(ds), fig_dir / f"traj_{i:03d}.png"), f"trajectories: {ds}")

    _smoke_section(r, ok, results, fig_dir)
    _validation_section(r, results)
    _halves_section(r, results)

    # --- failures and the manifest ------------------------------------------------
    bad = table[table["status"] != "ok"]
    if len(bad):
        r.heading("Failed and skipped runs")
        fb = bad[["dataset", "mapper", "filters", "seed", "status", "error"]].copy()
        fb.index = range(1, len(fb) + 1)
        fb.index.name = "#"
        r.table("failed", fb, "runs without a result, with their errors")
    r.heading("Manifest of every run")
    items_md, items_html = [], []
    for _, row in ok.iterrows():
        rj = results / "runs" / str(row["key"]) / "run.json"
        if not rj.exists():
            continue
        run = json.loads(rj.read_text())
        man = {"mapper": run["mapper"], "filters": run["filters"], "seed": run["seed"],
               "log": {k: run["log"].get(k) for k in ("path", "sha256", "scans", "duration_s")},
               "environment": run.get("environment", {})}
        text = json.dumps(man, indent=1, sort_keys=True, default=str)
        items_html.append(f"<details><summary>{html.escape(str(row['mapper']))} on {html.escape(str(row['dataset']))}"
                          f" (seed {row['seed']}, key {row['key']})</summary><pre>{html.escape(text)}</pre></details>")
        items_md.append(f"- `{row['key']}` {row['mapper']} on {row['dataset']} (seed {row['seed']}): "
                        f"params `{json.dumps(run['mapper']['params'], sort_keys=True)}`, "
                        f"git {run.get('environment', {}).get('git_revision', '?')}")
    r.raw_html("".join(items_html), "\n".join(items_md) + "\n")
    body = "\n".join(r.html)
    atomic_write_text(out / "index.html", f"<!doctype html><html><head><meta charset='utf-8'><title>smokenav report: "
                      f"{html.escape(suite['name'])}</title><style>{CSS}</style></head><body>{body}</body></html>\n")
    atomic_write_text(out / "report.md", "\n".join(r.md))
    return out / "index.html"


ODOMETRY_SLACK = 0.10  # a mapper with odometry may end at most this share above the odometry baseline's ATE
ODOMETRY_MARGIN_M = 0.01  # plus this (m): below it, ATEs differ by run-to-run noise (ideal odometry has ~0)
GRAPH_FLOOR_M = 0.03  # karto and lago: ATE at most max(2 x gmapping's, this)
NO_ODOMETRY = ("hector",)  # mappers that use no odometry by design (``hector-odom`` is hector with it)


def _warnings_section(r: _Report, table: pd.DataFrame) -> None:
    """What the logs' readers warned of, once per log: a mapper's figures on a log without odometry, or with an
    assumed laser mount, read differently."""
    if "log_warnings" not in table:
        return
    seen: dict[str, set[str]] = {}
    for ds, text in zip(table["dataset"], table["log_warnings"], strict=True):
        if isinstance(text, str) and text.strip():
            seen.setdefault(str(ds), set()).update(w.strip() for w in text.split(" | ") if w.strip())
    if not seen:
        return
    r.heading("Log warnings")
    t = pd.DataFrame([{"dataset": ds, "warning": w} for ds, ws in seen.items() for w in sorted(ws)])
    t.index = range(1, len(t) + 1)
    t.index.name = "#"
    r.table("log_warnings", t, "what the readers warned of, per log (every run on the log shares it)")


def robustness_failures(ok: pd.DataFrame) -> pd.DataFrame:
    """Per dataset with an ``odometry`` baseline, every other mapper whose mean ATE over seeds breaks a bound:
    above the baseline by more than :data:`ODOMETRY_SLACK` and :data:`ODOMETRY_MARGIN_M`, or (karto and lago)
    above max(2 x gmapping's, :data:`GRAPH_FLOOR_M`). One row per failure, with the bound it broke."""
    cols = ["dataset", "mapper", "ATE (m)", "odometry ATE (m)", "gmapping ATE (m)", "bound broken", "uses odometry"]
    d = ok.dropna(subset=["ate_rmse_m"]) if "ate_rmse_m" in ok else pd.DataFrame()
    if d.empty:
        return pd.DataFrame(columns=cols)
    m = d.groupby(["dataset", "mapper"], sort=False)["ate_rmse_m"].mean()
    rows = []
    for ds in dict.fromkeys(d["dataset"]):
        per = m.loc[ds]
        if "odometry" not in per.index:
            continue
        odo = float(per["odometry"])
        gm = float(per["gmapping"]) if "gmapping" in per.index else math.nan
        for mapper, a in per.items():
            if mapper == "odometry":
                continue
            broken = []
            if a > (1.0 + ODOMETRY_SLACK) * odo + ODOMETRY_MARGIN_M:
                broken.append(f"> odometry +{ODOMETRY_SLACK:.0%} +{ODOMETRY_MARGIN_M} m")
            if str(mapper).startswith(("karto", "lago")) and math.isfinite(gm) and a > max(2 * gm, GRAPH_FLOOR_M):
                broken.append(f"> max(2 x gmapping, {GRAPH_FLOOR_M} m)")
            if broken:
                rows.append([ds, mapper, float(a), odo, gm, "; ".join(broken), str(mapper) not in NO_ODOMETRY])
    return pd.DataFrame(rows, columns=cols)


def _robustness_section(r: _Report, ok: pd.DataFrame) -> None:
    f = robustness_failures(ok)
    d = ok.dropna(subset=["ate_rmse_m"])
    worlds = d[d["dataset"].isin(d.loc[d["mapper"] == "odometry", "dataset"])]
    if worlds.empty or set(worlds["mapper"]) == {"odometry"}:
        return
    r.heading("Failures against the odometry baseline")
    r.para(f"Every mapper on every dataset that has an odometry baseline, by mean ATE over seeds: a failure is an "
           f"ATE above the baseline's by more than {ODOMETRY_SLACK:.0%} plus {ODOMETRY_MARGIN_M} m, or, for karto "
           f"and lago, above max(2 x gmapping's, {GRAPH_FLOOR_M} m). Hector without odometry ("
           + ", ".join(NO_ODOMETRY) + ") cannot use the baseline's information by design; its rows say so.")
    n = worlds.groupby("mapper", sort=False)["dataset"].nunique()
    fails = f.groupby("mapper", sort=False).size() if len(f) else pd.Series(dtype=int)
    summary = pd.DataFrame({"datasets": n, "failures": fails.reindex(n.index).fillna(0).astype(int)})
    summary = summary.drop(index="odometry", errors="ignore")
    summary["uses odometry"] = [str(k) not in NO_ODOMETRY for k in summary.index]
    summary.index.name = "mapper"
    r.table("robustness_summary", summary, "datasets with an odometry baseline, and the failures per mapper")
    if len(f):
        t = f.copy()
        t.index = range(1, len(t) + 1)
        t.index.name = "#"
        r.table("robustness_failures", t, "failures: the mapper's ATE, the baselines', and the bound broken")
    else:
        r.para("No mapper broke a bound.")


def _validation_section(r: _Report, results: Path) -> None:
    """The blind validations of the diagnosis written under RESULTS/validation/ by `smokenav diagnose-validate`
    (read as JSON: the report does not import the diagnosis)."""
    rows = []
    for f in sorted((results / "validation").glob("*/summary.json")):
        try:
            body = json.loads(f.read_text())
            s, st = body["summary"], body["settings"]
        except (OSError, ValueError, KeyError) as exc:
            r.para(f"{f}: not a validation summary ({exc})")
            continue

        def pct(x: Any) -> float:
            return 100.0 * float(x) if x is not None and math.isfinite(float(x)) else math.nan

        rows.append({"validation": f.parent.name, "kind": s["kind"], "world model": st.get("world_model", ""),
                     "seed": st.get("seed"), "cases": s["cases"], "observable": s["observable"],
                     "right": f"{s['right']}/{s['out_of']}", "right %": pct(s.get("rate")),
                     "median parameter error %": pct(s.get("median_param_error")),
                     "median gap closed %": pct(s.get("median_gap_closed")), "gaps": s.get("gaps"),
                     "meets targets": {True: "yes", False: "no", None: "–"}[s.get("meets_targets")]})
    if not rows:
        return
    r.heading("Blind validation of the diagnosis")
    r.para("Each case is a generated log with withheld effects, diagnosed without being told them (`smokenav "
           "diagnose-validate`). which: the withheld effect ranked first, the median relative parameter error of "
           "those, and the median gap closed (1 − |gap after| / |gap before|) over the mapper gaps above run-to-run "
           "noise; targets 90 %, 20 % and 80 % over at least 20 observable cases. pairs: the withheld effects "
           "found in the selected set. stages: the stage named first.")
    df = pd.DataFrame(rows)
    df.index = range(1, len(df) + 1)
    r.table("diagnosis_validation", df, "blind validation of the diagnosis")


def _halves_section(r: _Report, results: Path) -> None:
    """The out-of-sample tests of the diagnosis written under RESULTS/halves/ by `smokenav diagnose-halves`."""
    rows = []
    for f in sorted((results / "halves").glob("*/halves.json")):
        try:
            body = json.loads(f.read_text())
            fitted, gaps = body["fitted_first_half"], body["second_half"]["gap"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            r.para(f"{f}: not an out-of-sample result ({exc})")
            continue

        def pct(x: Any, ok: bool) -> float | str:
            return (100.0 * float(x) if x is not None else math.nan) if ok else "below noise"

        for m, g in sorted(gaps.items()):
            ok = bool(g.get("measurable"))
            rows.append({"log": f.parent.name, "fitted on the first half": " + ".join(fitted) or "nothing",
                         "mapper": m, "metric": g.get("metric") or "", "gap": g.get("gap"),
                         "after top": g.get("after_top"), "closed top %": pct(g.get("closed_top"), ok),
                         "after set": g.get("after_all"), "closed set %": pct(g.get("closed_all"), ok)})
    if not rows:
        return
    r.heading("Out of sample: first half fitted, second half measured")
    r.para("`smokenav diagnose-halves` fits the effects on a log's first half, then measures each mapper's gap "
           "between the log's second half and its twin, before and with those effects simulated (not refitted). "
           "Closed = 1 − |gap after| / |gap before|; target 70 %. A gap below run-to-run noise is not scored.")
    df = pd.DataFrame(rows)
    df.index = range(1, len(df) + 1)
    r.table("diagnosis_halves", df, "out-of-sample gap closed on the second half")


GROWTH_MIN_SCANS = 1500  # long enough for a trend (the real logs; the study's simulated trials have 805 scans)


def _growth_section(r: _Report, ok: pd.DataFrame, results: Path, fig_dir: Path) -> None:
    """CPU per scan against scan index on the long logs, and each run's growth figures
    (:mod:`smokenav.metrics.growth`); a graph mapper's back-end runs are marked."""
    from smokenav.metrics.growth import binned_cpu, cpu_growth

    rows: dict[str, dict[str, Any]] = {}
    curves: dict[str, dict[str, Any]] = {}
    first = ok.sort_values("seed", kind="stable") if "seed" in ok else ok
    for _, row in first.iterrows():
        d = results / "runs" / str(row["key"])
        if not (d / "timing.csv").exists() or str(row.get("log", "")).startswith("sim:"):
            continue  # recorded logs only: a generated suite has hundreds of runs, and its routes are short
        cpu_ns = np.rint(pd.read_csv(d / "timing.csv")["cpu_us"].to_numpy() * 1000).astype(np.int64)
        if len(cpu_ns) < GROWTH_MIN_SCANS:
            continue
        info = json.loads((d / "run.json").read_text()).get("info", {}) if (d / "run.json").exists() else {}
        runs = info.get("backend_runs", []) if isinstance(info, dict) else []
        g = cpu_growth(cpu_ns, runs)
        ds, mapper = str(row["dataset"]), str(row["mapper"])
        rows[f"{ds} / {mapper} / seed {row.get('seed', 0)}"] = g.as_dict()
        curves.setdefault(ds, {}).setdefault(mapper, (binned_cpu(cpu_ns), runs))
    if not rows:
        return
    r.heading("CPU per scan along the log")
    r.para("Whether a mapper's cost per scan stays flat as the log grows. ratio: mean CPU per scan over the last "
           "quarter of the scans divided by the first quarter's. trend: the Theil-Sen slope of 50 bin means against "
           "the scan index, times the number of scans, over the mean (0 flat, 1: the last scans cost one mean more "
           "than the first). A graph mapper's back end (the pose-graph solve after a loop closure) is timed inside "
           "its process() calls: backend_share is its part of all mapping CPU, backend_exponent the log-log slope of "
           "each solve's CPU against the graph's nodes (1: linear). The rate of map updates and loop closures "
           "follows the route, so a ratio is the route's as much as the mapper's.")
    r.table("cpu_growth", pd.DataFrame(rows).T, "CPU per scan along the log (recorded logs of at least "
            f"{GROWTH_MIN_SCANS} scans)")
    for i, (ds, per) in enumerate(curves.items()):
        r.figure(figures.cpu_per_scan_along_log(per, ds, fig_dir / f"growth_{i:03d}.png"),
                 f"CPU per scan against scan index: {ds}")


def _study_section(r: _Report, ok: pd.DataFrame, cpu: pd.DataFrame | None) -> None:
    """The study's Tables 4.1 and 4.2 (kNN in Stage) and Table IV (CPU load) beside ours, with rankings."""
    from .study import knn_tables, study_lines

    tables = knn_tables(ok)
    if not tables:
        return
    r.heading("The study's tables beside ours")
    r.para("Ours: mean and standard deviation over every ideal trial and seed of the world; the study's: one "
           "Stage run per mapper (Santos 2014, Tables 4.1 and 4.2, cells at 0.01 m). Printed side by side only "
           "where our ground truth is at 0.01 m too.")
    for world, (t, cell) in tables.items():
        r.table(f"study_{world}", t, f"kNN map error on {world}, ground-truth cells of {cell} m")
    for line in study_lines(tables, cpu):
        r.para(line)


def _paired_chains(ok: pd.DataFrame) -> pd.DataFrame:
    """Every filter chain against the mapper alone and against each other chain, paired by seed."""
    rows = []
    for (ds, m), g in ok.groupby(["dataset", "mapper_label"], sort=False):
        chains = list(dict.fromkeys(str(f) for f in g["filters"]))
        chains.sort(key=lambda f: f != "-")
        for i, fa in enumerate(chains):
            for fb in chains[i + 1:]:
                for value in ("knn_error_cells", "ate_rmse_m"):
                    if value not in g:
                        continue
                    va = g[g["filters"].astype(str) == fa].groupby("seed")[value].mean()
                    vb = g[g["filters"].astype(str) == fb].groupby("seed")[value].mean()
                    both = va.index.intersection(vb.index)
                    if len(both) < 2:
                        continue
                    c = paired(va[both].to_numpy(), vb[both].to_numpy())
                    rows.append({"dataset": ds, "mapper": m, "A": "alone" if fa == "-" else fa, "B": fb,
                                 "value": value, "seeds": c.n, "mean_A": c.mean_a, "mean_B": c.mean_b,
                                 "B_minus_A": c.diff, "ci95": f"[{c.lo:.3g}, {c.hi:.3g}]",
                                 "B_over_A": c.ratio, "wins_losses": f"{c.wins}/{c.losses}", "wilcoxon_p": c.p_value,
                                 "B_is": c.verdict})
    return pd.DataFrame(rows).set_index("dataset") if rows else pd.DataFrame()


def _smoke_section(r: _Report, ok: pd.DataFrame, results: Path, fig_dir: Path) -> None:
    """The SmokeNav layer: each mapper behind each filter chain, maps side by side, the density trace
    with the beams the layer replaced or dropped, and the layer's CPU per scan."""
    if "filters" not in ok or not (ok["filters"].astype(str) != "-").any():
        return
    r.heading("The SmokeNav layer")
    r.para("Each mapper alone and behind each filter chain, mean over seeds; 'vs alone' divides by the same "
           "mapper's figure without a filter on the same dataset.")
    rows = []
    for (ds, m, f), g in ok.groupby(["dataset", "mapper_label", "filters"], sort=False):
        base = ok[(ok["dataset"] == ds) & (ok["mapper_label"] == m) & (ok["filters"].astype(str) == "-")]
        knn, ate = g["knn_error_cells"].mean(), g["ate_rmse_m"].mean() if "ate_rmse_m" in g else math.nan
        cell = g["gt_cell_m"].iloc[0] if "gt_cell_m" in g else math.nan
        rows.append({"dataset": ds, "mapper": m, "filters": f, "seeds": len(g), "gt_cell_m": cell, "knn_cells": knn,
                     "knn_vs_alone": knn / base["knn_error_cells"].mean() if len(base) and f != "-" else math.nan,
                     "ate_m": ate, "ate_vs_alone": (ate / base["ate_rmse_m"].mean()
                                                    if len(base) and f != "-" and "ate_rmse_m" in base else math.nan)})
    tab = pd.DataFrame(rows).set_index("dataset")
    r.table("smoke_layer", tab, "kNN map error (cells) and ATE (m) per filter chain, mean over seeds")
    pairs = _paired_chains(ok)
    if len(pairs):
        r.para("Paired by seed (the same seed gives the same simulated noise to every chain): the mean difference "
               "B − A with its 95 % bootstrap interval over seeds and the Wilcoxon signed-rank p. 'better' and "
               "'worse' need the interval to exclude zero; 'no difference' means these seeds cannot tell A and B "
               "apart, whatever the means say.")
        r.table("smoke_layer_paired", pairs, "filter chains compared pairwise, per dataset and mapper (lower is better)")
    cpu: dict[str, list[np.ndarray]] = {}
    traces: dict[str, dict[str, pd.DataFrame]] = {}
    for _, row in ok[ok["filters"].astype(str) != "-"].iterrows():
        f = results / "runs" / str(row["key"]) / "layer.csv"
        if not f.exists():
            continue
        df = pd.read_csv(f)
        cpu.setdefault(str(row["filters"]), []).append(df["filter_cpu_us"].to_numpy())
        if int(row["seed"]) == int(ok["seed"].min()):
            traces.setdefault(str(row["dataset"]), {}).setdefault(str(row["filters"]), df)
    if cpu:
        c = pd.DataFrame({k: {"median_ms": float(np.median(np.concatenate(v))) / 1000.0,
                              "p95_ms": float(np.percentile(np.concatenate(v), 95)) / 1000.0,
                              "scans": int(sum(len(x) for x in v))} for k, v in sorted(cpu.items())}).T
        c.index.name = "filter chain"
        r.table("layer_cpu", c, "the layer's CPU per scan (ms), measured in the bench worker")
    for i, (ds, per) in enumerate(traces.items()):
        r.figure(figures.layer_over_time(per, str(ds), fig_dir / f"layer_{i:03d}.png"), f"the layer over time: {ds}")
    if "gt_map" not in ok:
        return
    seed0 = ok[ok["seed"] == ok["seed"].min()]
    n = 0
    for (ds, m), g in seed0.groupby(["dataset", "mapper_label"], sort=False):
        if len(g) < 2 or n >= 40:
            continue
        gt = g["gt_map"].iloc[0]
        if not (isinstance(gt, str) and gt and Path(gt).exists()) or g["knn_error_cells"].isna().all():
            continue
        order = sorted(g.itertuples(index=False), key=lambda t: (str(t.filters) != "-", str(t.filters)))
        panels = [("laser alone" if str(t.filters) == "-" else str(t.filters), results / "runs" / str(t.key),
                   pd.Series(t._asdict())) for t in order if not pd.isna(t.knn_error_cells)]
        p = figures.maps_side_by_side(panels, Path(gt), f"{m} on {ds}", fig_dir / f"smoke_maps_{n:03d}.png")
        r.figure(p, f"{m} on {ds}, by filter chain")
        n += 1
