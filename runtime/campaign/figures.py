"""Summaries, verdicts and figures of a campaign, computed from its rows (runs.parquet).

Figure kinds (a campaign file's ``figures`` list):

- ``scaling``: worst settling time (max over joints and draws) and peak |tau| against the initial
  error scale c, per controller (log axes);
- ``ecdf``: empirical CDF of the worst-joint settling time per controller (runs that did not settle
  keep the curve below 1);
- ``pareto``: worst settling time against peak |tau| along a gain sweep, per controller, its Pareto
  front marked;
- ``observers``: observer RMS error against the high-pass chattering measure along a gain sweep.

"Worst" is the max over joints; a run that did not settle (or diverged) counts as not settled.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from .. import verdicts
from .execute import joint_columns, worst
from .spec import Campaign


def _stats(v: np.ndarray) -> dict:
    f = v[np.isfinite(v)]
    if not f.size:
        return {"median": None, "p90": None, "max": None}
    return {"median": float(np.median(f)), "p90": float(np.quantile(f, 0.9)), "max": float(f.max())}


def _sweep_key(camp: Campaign) -> str | None:
    return camp.grid[0][0] if camp.grid else None


def _per_point(camp: Campaign, rows, c: str) -> list[dict]:
    """Per grid value of the first grid dimension: worst settling / peak torque over draws, medians."""
    key = _sweep_key(camp)
    sub = rows[rows.controller == c]
    out = []
    for v in camp.grid[0][1]:
        r = sub[sub[key] == v]
        st = worst(r, "settling_time")
        out.append({key: v, "settling_worst": None if np.isnan(st).any() else float(st.max()),
                    "peak_tau": float(np.nanmax(worst(r, "peak_tau"))) if len(r) else None,
                    "chattering_hp": float(np.nanmedian(worst(r, "chattering_hp"))),
                    "observer_rms": float(np.nanmedian(worst(r, "observer_rms"))),
                    "diverged": int(r.diverged.sum())})
    return out


def summarize(camp: Campaign, rows) -> dict:
    """Per-controller statistics, per-sweep-point tables and the verdicts (JSON-able)."""
    per = {}
    for c in camp.controllers:
        r = rows[rows.controller == c]
        st = worst(r, "settling_time")
        ratio = r[joint_columns(r, "reach_ratio")].to_numpy(float)
        defined = ~np.isnan(ratio).any(1)
        per[c] = {
            "runs": int(len(r)), "diverged": int(r.diverged.sum()),
            "not_settled": int(np.isnan(st).sum() - r.diverged.sum()),
            "settling_time": _stats(st), "settling_time_1e-2": _stats(worst(r, "settling_time_1e-2")),
            "peak_tau": _stats(worst(r, "peak_tau")),
            "chattering_hp": _stats(worst(r, "chattering_hp")),
            "observer_rms": _stats(worst(r, "observer_rms")),
            "min_rho": float(np.nanmin(r[joint_columns(r, "min_rho")].to_numpy(float)))
            if np.isfinite(r[joint_columns(r, "min_rho")].to_numpy(float)).any() else None,
            "reach_bound_met": None if not defined.any() else
            f"{int((ratio[defined] <= 1).all(1).sum())}/{int(defined.sum())}",
            "reach_ratio_max": float(ratio[defined].max()) if defined.any() else None,
        }
        if camp.grid:
            per[c]["sweep"] = _per_point(camp, rows, c)
    out = {"name": camp.name, "runs": int(len(rows)), "controllers": per, "sweep": _sweep_key(camp)}
    out["verdicts"] = _verdicts(camp, per)
    return out


def _verdicts(camp: Campaign, per: dict) -> list[tuple[str, str, str]]:
    claims = []
    names = list(per)
    if "scaling" in camp.figures and _sweep_key(camp) == "c":
        for c in names:
            sw = per[c]["sweep"]
            if sw[0]["settling_worst"] is None or sw[-1]["settling_worst"] is None:
                claims.append((f"{c}: settling time levels off as c grows", "no",
                               f"did not settle at c = {sw[0]['c'] if sw[0]['settling_worst'] is None else sw[-1]['c']:g}"))
                continue
            ones = [p for p in sw if p["c"] == 1.0]
            lo, hi = (ones[0] if ones else sw[0]), sw[-1]
            grow = hi["settling_worst"] / lo["settling_worst"]
            claims.append((f"{c}: settling time levels off as c grows (c = {hi['c']:g} within 2x of c = {lo['c']:g})",
                           verdicts.yes_no(grow <= 2.0),
                           f"{lo['settling_worst']:.3g} s -> {hi['settling_worst']:.3g} s (x{grow:.2f}); "
                           f"peak abs(tau) {lo['peak_tau']:.3g} -> {hi['peak_tau']:.3g} N m"))
    if "ecdf" in camp.figures:
        med = {c: per[c]["settling_time"]["median"] for c in names}
        p90 = {c: per[c]["settling_time"]["p90"] for c in names}
        if "proposed" in names:
            claims.append(("proposed has the smallest median settling time", verdicts.smallest(med, "proposed"),
                           ", ".join(f"{c} {_f(med[c])}" for c in names)))
            claims.append(("proposed has the smallest 90th-percentile settling time",
                           verdicts.smallest(p90, "proposed"), ", ".join(f"{c} {_f(p90[c])}" for c in names)))
            for q in ("p90", "max"):
                v = {c: per[c]["settling_time_1e-2"][q] for c in names}
                claims.append((f"proposed has the smallest {'90th-percentile' if q == 'p90' else 'worst'} "
                               "settling time at 1e-2 rad", verdicts.smallest(v, "proposed"),
                               ", ".join(f"{c} {_f(v[c])}" for c in names)))
    if "pareto" in camp.figures and "proposed" in names:
        fronts = {c: _front(per[c]["sweep"]) for c in names}
        dominated = [c for c in names if c != "proposed" and _dominates(fronts[c], fronts["proposed"])]
        claims.append(("no other law reaches a lower worst settling time at the same peak torque as proposed",
                       verdicts.yes_no(not dominated),
                       "dominated by " + (", ".join(dominated) if dominated else "none") + " (at some point of its front)"))
    if "observers" in camp.figures and "proposed" in names:
        key = _sweep_key(camp)
        at1 = {c: next((p["observer_rms"] for p in per[c]["sweep"] if p[key] == 1.0), math.nan) for c in names}
        claims.append(("at the default gains the AFTDO has the smallest observer RMS error",
                       verdicts.smallest(at1, "proposed"), ", ".join(f"{c} {_f(at1[c])}" for c in names)))
        fronts = {c: _front(per[c]["sweep"], "chattering_hp", "observer_rms") for c in names}
        dominated = [c for c in names if c != "proposed" and _dominates(fronts[c], fronts["proposed"])]
        claims.append(("no other observer is more accurate at less chattering than the AFTDO somewhere on its sweep",
                       verdicts.yes_no(not dominated),
                       "AFTDO front point beaten in both by " + (", ".join(dominated) if dominated else "none")))
    return claims


def _f(v) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.4g}"


def _front(sweep: list[dict], x: str = "peak_tau", y: str = "settling_worst") -> list[tuple[float, float]]:
    """(x, y) points (lower is better in both) not dominated by another point of the same sweep."""
    pts = [(p[x], p[y]) for p in sweep if p[y] is not None and p[x] is not None
           and math.isfinite(p[x]) and math.isfinite(p[y])]
    return sorted(p for p in pts if not any(q[0] <= p[0] and q[1] <= p[1] and q != p for q in pts))


def _dominates(front_a, front_b) -> bool:
    """Some point of A is strictly better in both torque and settling than some point of B, beyond ties."""
    return any(a[0] < b[0] and a[1] < b[1] and not verdicts.ties(a[1], b[1]) and not verdicts.ties(a[0], b[0])
               for a in front_a for b in front_b)


def summary_markdown(camp: Campaign, s: dict) -> str:
    lines = [f"# Campaign {camp.name}", "", camp.description.strip(), "",
             f"{s['runs']} runs ({camp.n_runs} per controller, seed {camp.seed}). "
             "Settling time: worst joint, |e1| <= 1e-3 rad from then on; 'not settled' includes diverged runs.", "",
             "| controller | runs | diverged | not settled | settling median | p90 | max | at 1e-2 rad: median | p90 "
             "| max | peak abs(tau) median | max | chattering_hp median | observer_rms median | min rho "
             "| reach bound met (rescaled) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c, p in s["controllers"].items():
        st, pt, s2 = p["settling_time"], p["peak_tau"], p["settling_time_1e-2"]
        lines.append(f"| {c} | {p['runs']} | {p['diverged']} | {p['not_settled']} | {_f(st['median'])} | "
                     f"{_f(st['p90'])} | {_f(st['max'])} | {_f(s2['median'])} | {_f(s2['p90'])} | {_f(s2['max'])} | "
                     f"{_f(pt['median'])} | {_f(pt['max'])} | "
                     f"{_f(p['chattering_hp']['median'])} | {_f(p['observer_rms']['median'])} | "
                     f"{_f(p['min_rho'])} | {p['reach_bound_met'] or 'n/a'} |")
    key = s["sweep"]
    if key:
        obs = "observers" in camp.figures
        caption = (f"Per value of {key}: observer RMS error (rad/s², median) / chattering_hp (N m, median):" if obs
                   else f"Per value of {key} (worst settling time over joints and draws / max peak abs(tau)):")
        lines += ["", caption, "",
                  "| controller | " + " | ".join(f"{key} = {p[key]:g}" if isinstance(p[key], (int, float)) else str(p[key])
                                              for p in next(iter(s["controllers"].values()))["sweep"]) + " |",
                  "|---|" + "---|" * len(camp.grid[0][1])]
        for c, p in s["controllers"].items():
            cells = [f"{_f(q['observer_rms'])} / {_f(q['chattering_hp'])}" if obs else
                     f"{_f(q['settling_worst'])} s / {_f(q['peak_tau'])} N m" for q in p["sweep"]]
            lines.append(f"| {c} | " + " | ".join(cells) + " |")
    if s["verdicts"]:
        lines += ["", verdicts.table(s["verdicts"])]
    return "\n".join(lines).rstrip() + "\n"


# ------------------------------------------------------------------------------ figures


def _fig(ncols: int = 1, nrows: int = 1, w: float = 6.0, h: float = 4.0):
    from matplotlib.figure import Figure
    fig = Figure(figsize=(w * ncols, h * nrows), layout="constrained")
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def draw(camp: Campaign, rows, out: Path) -> list[Path]:
    """Every figure kind the campaign asks for; returns the PNG paths."""
    from ..plots import controller_color
    out = Path(out)
    paths = []
    key = _sweep_key(camp)
    for kind in camp.figures:
        if kind == "ecdf":
            fig, ax = _fig(2)
            for k, (metric, tol) in enumerate((("settling_time", "1e-3"), ("settling_time_1e-2", "1e-2"))):
                for i, c in enumerate(camp.controllers):
                    st = np.sort(worst(rows[rows.controller == c], metric))
                    y = np.arange(1, st.size + 1) / st.size
                    ax[0, k].step(st[np.isfinite(st)], y[np.isfinite(st)], where="post", label=c,
                                  color=controller_color(c, i))
                ax[0, k].set(xlabel=f"settling time to {tol} rad, worst joint (s)", ylabel="fraction of runs settled",
                             title=f"{camp.name}: ECDF at {tol} rad ({camp.n_runs} samples per controller)")
                ax[0, k].grid(alpha=0.3)
                ax[0, k].legend(fontsize=8)
        elif kind in ("scaling", "pareto", "observers") and key:
            fig, ax = _fig(2 if kind == "scaling" else 1)
            for i, c in enumerate(camp.controllers):
                sw = _per_point(camp, rows, c)
                col = controller_color(c, i)
                st = np.array([np.nan if p["settling_worst"] is None else p["settling_worst"] for p in sw])
                if kind == "scaling":
                    x = np.array([p[key] for p in sw], float)
                    ax[0, 0].plot(x, st, "o-", color=col, label=c, ms=3)
                    ax[0, 1].plot(x, [p["peak_tau"] for p in sw], "o-", color=col, label=c, ms=3)
                elif kind == "pareto":
                    pt = np.array([p["peak_tau"] for p in sw])
                    ax[0, 0].plot(pt, st, "o", color=col, ms=3, alpha=0.5)
                    front = _front(sw)
                    if front:
                        ax[0, 0].plot(*zip(*front), "s-", color=col, ms=5, mfc="none", label=c)
                else:
                    ax[0, 0].plot([p["chattering_hp"] for p in sw], [p["observer_rms"] for p in sw], "o-",
                                  color=col, label=c, ms=3)
            if kind == "scaling":
                ax[0, 0].set(xscale="log", yscale="log", xlabel="initial error scale c (rad)",
                             ylabel="worst settling time (s)", title="settling time (max over joints and directions)")
                ax[0, 1].set(xscale="log", yscale="log", xlabel="initial error scale c (rad)",
                             ylabel="peak |tau| (N m)", title="peak torque (max over joints and directions)")
            elif kind == "pareto":
                ax[0, 0].set(xscale="log", yscale="log", xlabel="peak |tau|, max over joints and draws (N m)",
                             ylabel="worst settling time (s)",
                             title=f"{camp.name}: {key} swept; lines: Pareto fronts")
            else:
                ax[0, 0].set(xscale="log", yscale="log", xlabel="chattering_hp, median (N m)",
                             ylabel="observer RMS error, median (rad/s²)", title=f"{camp.name}: sweep of {key}")
            for a in ax.ravel():
                a.grid(alpha=0.3, which="both")
                a.legend(fontsize=8)
        else:
            continue
        path = out / f"{camp.name}_{kind}.png"
        tmp = path.with_name(f".{path.name}.tmp")
        fig.savefig(tmp, dpi=120, format="png")
        os.replace(tmp, path)
        paths.append(path)
    return paths
