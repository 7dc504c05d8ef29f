"""Summaries and verdicts of a campaign, computed from its rows (runs.parquet).

"Worst" is the max over joints; a run that did not settle (or diverged) counts as not settled.
A grid point of a controller is a combination of the grid dimensions that act on it: a dimension
that sets a gain the controller does not have (``gains.beta_a`` for the FTDO) leaves its runs
unchanged, so those rows are duplicates and the controller's sweep keeps the first of them.
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from .. import verdicts
from .execute import joint_columns, worst
from .spec import Campaign


def _stats(v: np.ndarray) -> dict:
    f = v[np.isfinite(v)]
    if not f.size:
        return {"median": None, "p90": None, "max": None}
    return {"median": float(np.median(f)), "p90": float(np.quantile(f, 0.9)), "max": float(f.max())}


def sweep_key(camp: Campaign) -> str | None:
    return camp.grid[0][0] if camp.grid else None


def acting(camp: Campaign, c: str) -> set[str]:
    """The grid dimensions that change controller c's runs: ``gains.<g>`` and ``scale.<group>``
    only where c has such a gain, ``controllers.<id>.*`` only for that id; every other one."""
    from ..simulate import controller_gains
    gains = controller_gains(camp.scenario, c)
    out = set()
    for key, _ in camp.grid:
        head, _, rest = key.partition(".")
        if head == "gains":
            acts = rest in gains
        elif head == "scale":
            acts = any(g in gains for g in camp.scales.get(rest, ()))
        elif head == "controllers":
            acts = rest.split(".", 1)[0] == c
        else:
            acts = True
        if acts:
            out.add(key)
    return out


def default_value(camp: Campaign, key: str):
    """The value of grid dimension ``key`` that leaves the scenario as it is (None: not known)."""
    head, _, rest = key.partition(".")
    if head == "scale":
        return 1.0
    if head == "gains":
        return camp.base["gains"].get(rest)
    return None


def per_point(camp: Campaign, rows, c: str) -> list[dict]:
    """Per grid point (grid order, first dimension slowest) of the dimensions acting on c: worst
    settling / peak torque over draws, medians of the rest. A dimension that does not act on c is
    None in its points (its runs at the other values are the same rows)."""
    sub = rows[rows.controller == c]
    act = acting(camp, c)
    out = []
    for values in itertools.product(*(v for _, v in camp.grid)):
        point = dict(zip((k for k, _ in camp.grid), values))
        if any(k not in act and v != vals[0] for (k, vals), v in zip(camp.grid, values)):
            continue
        mask = np.ones(len(sub), bool)
        for k, v in point.items():
            mask &= (sub[k] == v).to_numpy()
        r = sub[mask]
        st = worst(r, "settling_time")
        out.append({**{k: (v if k in act else None) for k, v in point.items()},
                    "settling_worst": None if np.isnan(st).any() or not len(r) else float(st.max()),
                    "peak_tau": float(np.nanmax(worst(r, "peak_tau"))) if len(r) else None,
                    "chattering_hp": float(np.nanmedian(worst(r, "chattering_hp"))) if len(r) else None,
                    "observer_rms": float(np.nanmedian(worst(r, "observer_rms"))) if len(r) else None,
                    "diverged": int(r.diverged.sum())})
    return out


def at_default(camp: Campaign, sweep: list[dict]) -> dict | None:
    """The point of a sweep at the scenario's own gains (every acting dimension at its default)."""
    for p in sweep:
        if all(p[k] is None or p[k] == default_value(camp, k) for k, _ in camp.grid):
            return p
    return None


def sweep_lines(camp: Campaign, sweep: list[dict]) -> list[tuple[dict, list[dict]]]:
    """A sweep cut into lines along the first grid dimension: (values of the others, points)."""
    key = sweep_key(camp)
    out: dict[tuple, list[dict]] = {}
    for p in sweep:
        rest = tuple((k, p[k]) for k, _ in camp.grid[1:] if p[k] is not None)
        out.setdefault(rest, []).append(p)
    return [(dict(k), sorted(v, key=lambda p: p[key])) for k, v in out.items()]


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
            per[c]["sweep"] = per_point(camp, rows, c)
    out = {"name": camp.name, "runs": int(len(rows)), "controllers": per, "sweep": sweep_key(camp)}
    out["verdicts"] = _verdicts(camp, per)
    return out


def _verdicts(camp: Campaign, per: dict) -> list[tuple[str, str, str]]:
    claims = []
    names = list(per)
    if "scaling" in camp.figures and sweep_key(camp) == "c":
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
        fronts = {c: front(per[c]["sweep"]) for c in names}
        dominated = [c for c in names if c != "proposed" and _dominates(fronts[c], fronts["proposed"])]
        claims.append(("no other law reaches a lower worst settling time at the same peak torque as proposed",
                       verdicts.yes_no(not dominated),
                       "dominated by " + (", ".join(dominated) if dominated else "none") + " (at some point of its front)"))
    if "observers" in camp.figures and "proposed" in names:
        at1 = {c: (at_default(camp, per[c]["sweep"]) or {}).get("observer_rms", math.nan) for c in names}
        at1 = {c: math.nan if v is None else v for c, v in at1.items()}
        claims.append(("at the default gains the AFTDO has the smallest observer RMS error",
                       verdicts.smallest(at1, "proposed"), ", ".join(f"{c} {_f(at1[c])}" for c in names)))
        fronts = {c: front(per[c]["sweep"], "chattering_hp", "observer_rms") for c in names}
        dominated = [c for c in names if c != "proposed" and _dominates(fronts[c], fronts["proposed"])]
        claims.append(("no other observer is more accurate at less chattering than the AFTDO somewhere on its sweep",
                       verdicts.yes_no(not dominated),
                       "AFTDO front point beaten in both by " + (", ".join(dominated) if dominated else "none")))
    return claims


def _f(v) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.4g}"


def front(sweep: list[dict], x: str = "peak_tau", y: str = "settling_worst") -> list[tuple[float, float]]:
    """(x, y) points (lower is better in both) not dominated by another point of the same sweep."""
    pts = [(p[x], p[y]) for p in sweep if p[y] is not None and p[x] is not None
           and math.isfinite(p[x]) and math.isfinite(p[y])]
    return sorted(p for p in pts if not any(q[0] <= p[0] and q[1] <= p[1] and q != p for q in pts))


def _dominates(front_a, front_b) -> bool:
    """Some point of A is strictly better in both torque and settling than some point of B, beyond ties."""
    return any(a[0] < b[0] and a[1] < b[1] and not verdicts.ties(a[1], b[1]) and not verdicts.ties(a[0], b[0])
               for a in front_a for b in front_b)


def markdown(camp: Campaign, s: dict) -> str:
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
        others = len(camp.grid) > 1
        table = ["", caption, "",
                  "| controller | " + ("other dimensions | " if others else "")
                  + " | ".join(f"{key} = {v:g}" if isinstance(v, (int, float)) else f"{key} = {v}" for v in camp.grid[0][1])
                  + " |", "|---|" + ("---|" if others else "") + "---|" * len(camp.grid[0][1])]
        for c, p in s["controllers"].items():
            for rest, pts in sweep_lines(camp, p["sweep"]):
                cells = [f"{_f(q['observer_rms'])} / {_f(q['chattering_hp'])}" if obs else
                         f"{_f(q['settling_worst'])} s / {_f(q['peak_tau'])} N m" for q in pts]
                label = (", ".join(f"{k} = {v:g}" for k, v in rest.items())
                         or "no effect of " + ", ".join(k for k, _ in camp.grid[1:]))
                table.append(f"| {c} | " + (f"{label} | " if others else "") + " | ".join(cells) + " |")
        lines += table
    if s["verdicts"]:
        lines += ["", verdicts.table(s["verdicts"])]
    return "\n".join(lines).rstrip() + "\n"
