"""Summaries of a campaign, computed from its rows (runs.parquet): per-controller statistics,
per-sweep-point tables, the claims (runtime/campaign/claims.py) and summary.md.

"Worst" is the max over joints. Settling times are right-censored at the horizon (SPEC §12): a run
that did not settle (or diverged) is counted, never dropped; its quantiles come from Kaplan-Meier
(runtime.verdicts.censored) and read "> H" beyond the last settled run. A grid point of a
controller is a combination of the grid dimensions that act on it: a dimension that sets a gain
the controller does not have (``gains.beta_a`` for the FTDO) leaves its runs unchanged, so those
rows are duplicates and the controller's sweep keeps the first of them.
"""
from __future__ import annotations

import itertools

import numpy as np

from ..verdicts import censored
from ..verdicts.rules import above, fmt, table as claims_table
from .execute import joint_columns, worst
from .spec import Campaign


def _stats(v: np.ndarray) -> dict:
    """Median / p90 / max of the finite values (peak torque, chattering, observer error; a diverged
    run has none)."""
    f = v[np.isfinite(v)]
    if not f.size:
        return {"median": None, "p90": None, "max": None}
    return {"median": float(np.median(f)), "p90": float(np.quantile(f, 0.9)), "max": float(f.max())}


def value_text(v) -> str:
    """A grid value for a label: a number as ``:g``, anything else (a text value such as
    ``sensing.velocity = "exact"``) as it is."""
    if isinstance(v, int) and not isinstance(v, bool):
        return str(v)                                   # 1048576 counts, not 1.04858e+06
    return f"{v:g}" if isinstance(v, float) else str(v)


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
    settling time (None: some draw did not settle, the worst is beyond the horizon; "censored"
    counts those draws), peak torque and time at the torque limit over draws, medians of the rest.
    A dimension that does not act on c is None in its points (its runs at the other values are the
    same rows)."""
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
                    "censored": int(np.isnan(st).sum()),
                    "time_saturated": float(np.nanmax(worst(r, "time_saturated"))) if len(r) else None,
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


def _finest_first(v) -> float:
    """Order of an encoder's counts from the finest: 0 (exact) first, then the most counts."""
    return -np.inf if v == 0 else -float(v)


def sensing_limits(camp: Campaign, sweep: list[dict]) -> list[dict]:
    """Per line of the sweep (the values of every grid dimension but the first, the encoder's
    counts): the coarsest counts at which the law still settles with every finer encoder settling
    too ("coarsest": None when not even the finest settles), and how many of the line's points
    settled. 0 counts is the exact encoder, the finest."""
    key = sweep_key(camp)
    out = []
    for rest, pts in sweep_lines(camp, sweep):
        coarsest = None
        for p in sorted(pts, key=lambda p: _finest_first(p[key])):
            if p["settling_worst"] is None:
                break
            coarsest = p[key]
        out.append({**rest, "coarsest": coarsest, "settled": sum(p["settling_worst"] is not None for p in pts),
                    "points": len(pts)})
    return out


def summarize(camp: Campaign, rows) -> dict:
    """Per-controller statistics, per-sweep-point tables and the claims (JSON-able)."""
    from .claims import campaign_claims          # claims reads this module's sweeps
    horizon = float(camp.base["horizon"])
    per = {}
    for c in camp.controllers:
        r = rows[rows.controller == c]
        st = worst(r, "settling_time")
        ratio = r[joint_columns(r, "reach_ratio")].to_numpy(float)
        defined = ~np.isnan(ratio).any(1)
        per[c] = {
            "runs": int(len(r)), "diverged": int(r.diverged.sum()),
            "settling_time": censored.summary(st, horizon),
            "settling_time_1e-2": censored.summary(worst(r, "settling_time_1e-2"), horizon),
            "peak_tau": _stats(worst(r, "peak_tau")),
            "chattering_hp": _stats(worst(r, "chattering_hp")),
            "observer_rms": _stats(worst(r, "observer_rms")),
            "min_rho": float(np.nanmin(r[joint_columns(r, "min_rho")].to_numpy(float)))
            if np.isfinite(r[joint_columns(r, "min_rho")].to_numpy(float)).any() else None,
            "reach_bound_met": None if not defined.any() else
            f"{int((ratio[defined] <= 1).all(1).sum())}/{int(defined.sum())}",
            "reach_ratio_max": float(ratio[defined].max()) if defined.any() else None,
        }
        lim = np.asarray(camp.scenario.tau_max, float)
        if np.isfinite(lim).all() and len(set(lim.tolist())) > 1:      # joints' limits differ: the share matters
            per[c]["peak_share"] = _stats((r[joint_columns(r, "peak_tau")].to_numpy(float) / lim).max(1))
        if camp.grid:
            per[c]["sweep"] = per_point(camp, rows, c)
        if "sensing" in camp.figures and camp.grid:
            per[c]["sensing_limits"] = sensing_limits(camp, per[c]["sweep"])
    out = {"name": camp.name, "runs": int(len(rows)), "horizon": horizon, "controllers": per, "sweep": sweep_key(camp)}
    out["claims"] = campaign_claims(camp, rows, per)
    return out


def markdown(camp: Campaign, s: dict) -> str:
    H = s["horizon"]
    share = any("peak_share" in p for p in s["controllers"].values())
    lines = [f"# Campaign {camp.name}", "", camp.description.strip(), "",
             f"{s['runs']} runs ({camp.n_runs} per controller, seed {camp.seed}). Settling time: worst joint, "
             f"abs(e1) <= 1e-3 rad from then on; a run not settled by the horizon H = {H:g} s (or diverged) is "
             "censored there: quantiles are Kaplan-Meier estimates, '> H' beyond the last settled run.", "",
             "| controller | runs | diverged | censored | settling median | p90 | max | at 1e-2 rad: censored | median "
             "| p90 | max | peak abs(tau) median | max | chattering_hp median | observer_rms median | min rho "
             "| reach bound met (rescaled) |" + (" peak abs(tau_i)/tau_max,i median | max |" if share else ""),
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|" + ("---|---|" if share else "")]
    for c, p in s["controllers"].items():
        st, pt, s2 = p["settling_time"], p["peak_tau"], p["settling_time_1e-2"]
        lines.append(f"| {c} | {p['runs']} | {p['diverged']} | {st['censored']} | {fmt(st['median'])} | "
                     f"{fmt(st['p90'])} | {fmt(st['max'])} | {s2['censored']} | {fmt(s2['median'])} | {fmt(s2['p90'])} | "
                     f"{fmt(s2['max'])} | {fmt(pt['median'])} | {fmt(pt['max'])} | "
                     f"{fmt(p['chattering_hp']['median'])} | {fmt(p['observer_rms']['median'])} | "
                     f"{fmt(p['min_rho'])} | {p['reach_bound_met'] or 'n/a'} |"
                     + (f" {100 * p['peak_share']['median']:.1f} % | {100 * p['peak_share']['max']:.1f} % |" if share else ""))
    key = s["sweep"]
    if key:
        obs = "observers" in camp.figures
        caption = (f"Per value of {key}: observer RMS error (rad/s², median) / chattering_hp (N m, median):" if obs
                   else f"Per value of {key} (worst settling time over joints and draws, '> H' when a draw did not "
                        "settle, with the number of such draws / max peak abs(tau)):")
        others = len(camp.grid) > 1
        table = ["", caption, "",
                 "| controller | " + ("other dimensions | " if others else "")
                 + " | ".join(f"{key} = {value_text(v)}" for v in camp.grid[0][1])
                 + " |", "|---|" + ("---|" if others else "") + "---|" * len(camp.grid[0][1])]
        for c, p in s["controllers"].items():
            for rest, pts in sweep_lines(camp, p["sweep"]):
                cells = [f"{fmt(q['observer_rms'])} / {fmt(q['chattering_hp'])}" if obs else
                         f"{fmt(above(H) if q['settling_worst'] is None else q['settling_worst'])} s"
                         + (f" ({q['censored']}/{camp.samples} censored)" if q["censored"] else "")
                         + f" / {fmt(q['peak_tau'])} N m" for q in pts]
                label = (", ".join(f"{k} = {value_text(v)}" for k, v in rest.items())
                         or "no effect of " + ", ".join(k for k, _ in camp.grid[1:]))
                table.append(f"| {c} | " + (f"{label} | " if others else "") + " | ".join(cells) + " |")
        lines += table
    if "sensing" in camp.figures and key:
        lines += _limits_table(camp, s)
    if s["claims"]:
        lines += ["", claims_table(s["claims"])]
    return "\n".join(lines).rstrip() + "\n"


def _limits_table(camp: Campaign, s: dict) -> list[str]:
    """The coarsest encoder at which each law settles (sensing_limits), a column per value of the
    second grid dimension."""
    key = sweep_key(camp)
    col, values = (camp.grid[1][0], camp.grid[1][1]) if len(camp.grid) > 1 else (None, (None,))
    out = ["", f"Coarsest {key} at which each law still settles to 1e-3 rad by the horizon, every finer value "
               "settling too (0: the exact encoder; 'none': not even the finest; in brackets the points of the line "
               "that settled):", "",
           "| controller | other dimensions | " + " | ".join(f"{col} = {value_text(v)}" for v in values) + " |",
           "|---|---|" + "---|" * len(values)]
    for c, p in s["controllers"].items():
        rows: dict[tuple, dict] = {}
        for lim in p["sensing_limits"]:
            rest = tuple((k, lim[k]) for k, _ in camp.grid[2:] if k in lim)
            rows.setdefault(rest, {})[lim.get(col)] = lim
        for rest, cells in rows.items():
            label = ", ".join(f"{k} = {value_text(v)}" for k, v in rest) or "-"
            out.append(f"| {c} | {label} | " + " | ".join(
                ("none" if cells[v]["coarsest"] is None else value_text(cells[v]["coarsest"]))
                + f" ({cells[v]['settled']}/{cells[v]['points']})" if v in cells else "-" for v in values) + " |")
    return out
