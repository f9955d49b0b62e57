"""``DIR/report.md``, ``DIR/index.html`` and their figures, from a :class:`~.diagnosis.Diagnosis`."""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np

from smokenav.core.io import atomic_write_text

from .diagnosis import Diagnosis
from .gap import MapperGap
from .verdict import fmt


def _figures(d: Diagnosis, out: Path) -> list[tuple[str, str]]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = d.where
    figs: list[tuple[str, str]] = []

    def save(fig: object, name: str, caption: str) -> None:
        fig.tight_layout()  # type: ignore[attr-defined]
        fig.savefig(out / name, dpi=110)  # type: ignore[attr-defined]
        plt.close(fig)  # type: ignore[arg-type]
        figs.append((name, caption))

    # real and twin distributions overlaid
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    lr, lt = w.laser.real_ranges, w.laser.twin_ranges
    if lr.size:
        bins = np.linspace(0.0, float(np.percentile(np.concatenate((lr, lt)), 99.5)) + 1e-6, 60)
        ax[0].hist(lt, bins, alpha=0.6, label="twin", color="tab:blue")
        ax[0].hist(lr, bins, alpha=0.6, label="log", color="tab:orange")
        ax[0].set(xlabel="range (m)", ylabel="beams", title="ranges")
        ax[0].legend()
    if w.laser.residual_sample.size:
        r = w.laser.residual_sample
        lim = float(np.percentile(np.abs(r), 99)) + 1e-6
        ax[1].hist(r, np.linspace(-lim, lim, 60), color="tab:orange", alpha=0.8, label="log - twin")
        ax[1].axvline(0.0, color="tab:blue", label="twin (zero)")
        ax[1].set(xlabel="range residual after the fit (m)", title="laser residuals")
        ax[1].legend()
    if w.odometry is not None:
        er, et = w.odometry.err_real[:, 1], w.odometry.err_twin[:, 1]
        lim = float(np.percentile(np.abs(np.concatenate((er, et))), 99)) + 1e-6
        b = np.linspace(-lim, lim, 50)
        ax[2].hist(et, b, alpha=0.6, label="twin", color="tab:blue")
        ax[2].hist(er, b, alpha=0.6, label="log", color="tab:orange")
        ax[2].set(xlabel="heading error per segment, bias removed (rad)", title="odometry")
        ax[2].legend()
    save(fig, "distributions.png", "The log's and the twin's distributions overlaid: ranges, laser residuals, "
                                   "odometry heading errors per segment.")

    # laser noise by range, dropouts by incidence, odometry error against distance and turn
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    sb = w.laser.sigma_by_range
    if sb:
        mid = [(lo + min(hi, 2 * lo + 2)) / 2 for lo, hi, _, _ in sb]
        ax[0].plot(mid, [s for _, _, s, _ in sb], "o-", color="tab:orange", label="log")
        ax[0].axhline(w.pair.fidelity.noise_m, ls=":", color="tab:blue", label="twin's fidelity")
        ax[0].set(xlabel="range (m)", ylabel="robust sigma of the residual (m)", title="laser noise by range")
        ax[0].legend()
    db = w.laser.dropout_by_incidence
    if db:
        ax[1].bar([(lo + hi) / 2 for lo, hi, *_ in db], [r for _, _, r, _, _ in db],
                  width=[(hi - lo) * 0.9 for lo, hi, *_ in db], color="tab:orange", label="log (twin: 0)")
        ax[1].set(xlabel="incidence (deg)", ylabel="share of the twin's hits lost", title="dropouts by incidence")
        ax[1].legend()
    if w.odometry is not None:
        o = w.odometry
        ax[2].scatter(o.seg_length + o.seg_turn, np.abs(o.err_real[:, 1]), s=6, color="tab:orange", label="log")
        ax[2].scatter(o.seg_length + o.seg_turn, np.abs(o.err_twin[:, 1]), s=6, color="tab:blue", label="twin")
        ax[2].set(xlabel="segment distance + turn (m + rad)", ylabel="|heading error| (rad)",
                  title="odometry error against motion")
        ax[2].legend()
    save(fig, "laser_odometry.png", "Laser noise by range and dropouts by incidence (after the fit; environment "
                                    "hotspots left out); odometry heading error against each segment's motion.")

    # the lag curve
    if w.timing.lags_s.size:
        fig, ax = plt.subplots(figsize=(6, 3.4))
        ax.plot(w.timing.lags_s, w.timing.cost_twin, label="twin", color="tab:blue")
        ax.plot(w.timing.lags_s, w.timing.cost_real, label="log", color="tab:orange")
        ax.set(xlabel="lag of the scans behind odometry (s)", ylabel="misalignment (normalised)",
               title="scan/odometry rotation alignment")
        ax.legend()
        save(fig, "lag.png", "Misalignment of scan-matched and odometry rotation against the assumed lag; the "
                             "minimum is the lag.")

    # the heat map over the map
    hm = w.heatmap
    grid = d.reference.world_map
    fig, ax = plt.subplots(figsize=(7, 6))
    h, wd = grid.height, grid.width
    occ = grid.occupied()
    ext = (grid.origin.x, grid.origin.x + wd * grid.resolution, grid.origin.y, grid.origin.y + h * grid.resolution)
    ax.imshow(np.where(occ, 0.0, 1.0), origin="lower", extent=ext, cmap="gray", vmin=0, vmax=1.2)
    he = (hm.origin[0], hm.origin[0] + hm.unexpected.shape[1] * hm.cell_m, hm.origin[1],
          hm.origin[1] + hm.unexpected.shape[0] * hm.cell_m)
    val = np.where(hm.aimed >= 5, hm.unexpected + hm.missing, np.nan)
    im = ax.imshow(val, origin="lower", extent=he, cmap="inferno", vmin=0, vmax=max(0.05, float(np.nanmax(val))
                   if np.isfinite(val).any() else 0.05), alpha=0.85)
    p = d.reference.path.poses
    ax.plot(p[:, 0], p[:, 1], color="tab:cyan", lw=0.6, label="path")
    fig.colorbar(im, ax=ax, label="share of returns that disagree with the map")
    ax.set(title="where the log sees what the map lacks or misses what it has", xlabel="x (m)", ylabel="y (m)")
    ax.set_aspect("equal")
    save(fig, "heatmap.png", "Environment heat map: per 0.25 m cell, the share of returns in front of the map's "
                             "surfaces (unexpected obstacles) or through them (missing surfaces).")

    # the gap over time
    if any(g.t_s.size for g in d.gaps):
        fig, ax = plt.subplots(figsize=(7, 3.4))
        for g in d.gaps:
            if g.t_s.size:
                ax.plot(g.t_s, g.gap_m, marker=".", label=g.mapper)
                if g.opens_at_s is not None:
                    ax.axvline(g.opens_at_s, ls=":", color=ax.lines[-1].get_color())
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set(xlabel="time (s)", ylabel="position error, log - twin (m)", title="the gap over time")
        ax.legend()
        save(fig, "gap.png", "Each mapper's position error on the log minus on the twin, 10 s windows; dotted: "
                             "where the gap opens.")
    # the gap before and after the effects
    rows = [(g.mapper, g.gap, *(_after_gap(d, g, tag) for tag in ("top", "all"))) for g in d.gaps
            if math.isfinite(g.gap)]
    if rows and d.gaps_after_top:
        fig, ax = plt.subplots(figsize=(6.5, 3.4))
        x = np.arange(len(rows))
        for k, (label, off) in enumerate((("ideal twin", -0.27), ("with the top effect", 0.0),
                                          ("with the set", 0.27))):
            ax.bar(x + off, [abs(r[1 + k]) if r[1 + k] is not None else 0.0 for r in rows], 0.25, label=label)
        ax.set_xticks(x, [f"{r[0]} ({next(g.metric for g in d.gaps if g.mapper == r[0])})" for r in rows])
        ax.set(ylabel="|gap| (log - twin)", title="the gap before and after the effects are simulated")
        ax.legend()
        save(fig, "gap_closed.png", "Each mapper's |gap| between the log and its twin: the ideal twin, the twin with "
                                    "the top effect, the twin with the selected set.")
    return figs


def _after_gap(d: Diagnosis, before: MapperGap, tag: str) -> float | None:
    gaps = d.gaps_after_top if tag == "top" else d.gaps_after_all
    a = next((g for g in gaps if g.mapper == before.mapper and g.metric == before.metric), None)
    return None if a is None else before.log - a.twin


def write_report(d: Diagnosis, out: Path, twin_bag: bool = True) -> dict[str, Path]:
    """Write diagnosis.json, report.md, index.html, the figures and (``twin_bag``) the ideal twin as
    ``twin.bag`` (with its map, true path and manifest) into ``out``."""
    from smokenav.datasets.sim.simulate import write_simulation

    from .twin import encode_like

    out.mkdir(parents=True, exist_ok=True)
    obj = d.as_dict()
    paths = {"json": atomic_write_text(out / "diagnosis.json", json.dumps(obj, indent=2, sort_keys=True) + "\n")}
    if twin_bag:
        bag_format = "ros2" if d.log.format == "ros2" else "ros1"
        name = "twin" if bag_format == "ros2" else "twin.bag"  # a ROS2 bag is a folder
        paths["twin"] = write_simulation(encode_like(d.where.twin, d.log), out / name, bag_format)["bag"]
    figs = _figures(d, out)
    md = ["# Sim-to-real diagnosis", "",
          (f"Log `{obj['log']['path']}`: {obj['log']['scans']} scans over {obj['log']['duration_s']:.1f} s. "
          f"World: {obj['reference']['world']}; path: {obj['reference']['path']}."), ""]
    est = obj["reference"]["estimate"]
    if est is not None:
        dis = est["disagreement_m"]
        md += [f"No ground truth was given: the path and map are **{est['mapper']}**'s estimate (the most "
               f"self-consistent of {', '.join(est['consistency'])}). Its disagreement with the next best is "
               f"{dis:.3f} m RMS: differences smaller than that are within the estimate's uncertainty."
               if dis is not None else f"No ground truth was given: the estimate is {est['mapper']}'s.", ""]
    if obj["twin"]["lag_compensated_s"]:
        md += [(f"The laser and environment were measured on a twin compensated for the "
               f"{obj['twin']['lag_compensated_s']:+.3f} s lag."), ""]
    md += ["## Verdict", ""] + [f"{i + 1}. {v}" for i, v in enumerate(obj["verdict"])] + [""]
    md += ["## Stages", "", "| stage | statistic | log | twin | difference (95 % CI) | tolerance | score |",
           "|---|---|---|---|---|---|---|"]
    for st in obj["stages"]:
        for s in st["statistics"]:
            ci = s["ci95"]
            cis = f" ({fmt(ci[0], s['unit'])} … {fmt(ci[1], s['unit'])})" if ci[0] is not None else ""
            mark = " **significant**" if s["significant"] else ""
            md.append(f"| {st['name']} | {s['name']} | {fmt(s['real'] or 0.0, s['unit'])} | "
                      f"{fmt(s['twin'] or 0.0, s['unit'])} | {fmt(s['difference'] or 0.0, s['unit'])}{cis} | "
                      f"{fmt(s['tolerance'] or 0.0, s['unit'])} | {s['score']:.1f}{mark} |")
    if obj["effects"]:
        md += ["", "## Which effect", "",
               ("Each candidate effect's parameters are estimated from the statistics, simulated in the twin, and "
               "measured against the ideal twin as the log was; *explains* is the share of the total discrepancy it "
               "removes."), "", "| effect | parameters (95 % CI) | explains |", "|---|---|---|"]
        for e in obj["effects"]:
            ps = ", ".join(f"{k} = {v:.4g} ({e['ci'][k][0]:.4g} … {e['ci'][k][1]:.4g})" if k in e["ci"]
                           else f"{k} = {v:.4g}" for k, v in e["params"].items()) or "(none)"
            md.append(f"| {e['name']} | {ps} | {e['share']:.0%} |")
    es = obj.get("effect_set")
    if es and es["effects"]:
        md += ["", "## The set of effects", "",
               (f"Selected stepwise (an effect joins or stays while it removes at least a significant statistic's "
                f"worth of discrepancy): **{' + '.join(es['effects'])}**, which together explain {es['share']:.0%}. "
                "The Shapley value shares what they explain among them; a pair's interaction is what the two "
                "explain together beyond the sum of what each explains alone (negative: they explain the same "
                "statistics)."), "", "| effect | Shapley share of the discrepancy |", "|---|---|"]
        md += [f"| {k} | {v:.0%} |" for k, v in es["shapley_share"].items()]
        if es["interactions"]:
            md += ["", "| pair | interaction (discrepancy units) |", "|---|---|"]
            md += [f"| {i['a']} × {i['b']} | {i['value']:+.1f} |" for i in es["interactions"]]
    md += ["", "## Mappers", "", ("| mapper | metric | log | twin | gap | gap opens at | gap with the top effect | "
           "closed | gap with the set | closed |"), "|---|---|---|---|---|---|---|---|---|---|"]
    for name, g in obj["gap"].items():
        if g["error"]:
            md.append(f"| {name} | failed: {g['error']} | | | | | | | | |")
            continue
        f3 = lambda v: "n/a" if v is None else f"{v:.3f}"
        pc = lambda v: "n/a" if v is None else f"{v:.0%}"
        opens = "never" if g["opens_at_s"] is None else f"{g['opens_at_s']:.0f} s"
        md.append(f"| {name} | {g['metric']} | {f3(g['log'])} | {f3(g['twin'])} | {f3(g['gap'])} | {opens} | "
                  f"{f3(g['after_top'])} | {pc(g['closed_top'])} | {f3(g['after_all'])} | {pc(g['closed_all'])} |")
    if obj["environment_hotspots"]:
        md += ["", "## Environment hotspots", "", "| x (m) | y (m) | in front | through | returns |",
               "|---|---|---|---|---|"]
        for h in obj["environment_hotspots"]:
            md.append(f"| {h['x']:.2f} | {h['y']:.2f} | {h['unexpected']:.0%} | {h['missing']:.0%} | {h['beams']} |")
    md += ["", "## Figures", ""] + [f"![{c}]({n})\n\n{c}\n" for n, c in figs]
    paths["md"] = atomic_write_text(out / "report.md", "\n".join(md) + "\n")
    body = "".join(f"<p>{html.escape(line)}</p>" if not line.startswith(("|", "#", "![")) else
                   (f"<h{line.count('#', 0, 3)}>{html.escape(line.lstrip('# '))}</h{line.count('#', 0, 3)}>"
                    if line.startswith("#") else "") for line in md)
    table_rows = "".join(
        f"<tr><td>{html.escape(st['name'])}</td><td>{html.escape(s['name'])}</td>"
        f"<td>{html.escape(fmt(s['difference'] or 0.0, s['unit']))}</td><td>{s['score']:.1f}</td>"
        f"<td>{'yes' if s['significant'] else ''}</td></tr>" for st in obj["stages"] for s in st["statistics"])
    imgs = "".join(f"<figure><img src='{n}' style='max-width:100%'><figcaption>{html.escape(c)}</figcaption></figure>"
                   for n, c in figs)
    page = (f"<!doctype html><html><head><meta charset='utf-8'><title>smokenav diagnosis</title></head><body>"
            f"{body}<table border='1' cellpadding='4'><tr><th>stage</th><th>statistic</th><th>log - twin</th>"
            f"<th>score</th><th>significant</th></tr>{table_rows}</table>{imgs}</body></html>\n")
    paths["html"] = atomic_write_text(out / "index.html", page)
    return paths
