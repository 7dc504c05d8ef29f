"""What a campaign's rows say about the paper's claims, by the rules of SPEC §12 (runtime.verdicts).

Which claims a campaign judges follows from its figures: ``scaling`` (a sweep of c) the fixed-time
slope test (with torque limits: its practical effect), ``ecdf`` (Monte-Carlo samples) the paired
settling-time comparison and the late exits from the settling band, ``pareto`` dominance of
settling time and peak torque, ``observers`` the observer accuracy at the default gains and the
accuracy/chattering trade-off. Every claim is a runtime.verdicts claim record.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats

from ..verdicts import censored, dominance, fixed_time, ideal_loop, paired
from ..verdicts.rules import MIN_SAMPLES, above, claim, combine, fmt, smallest, tol_text
from . import summary
from .execute import worst
from .spec import Campaign


def campaign_claims(camp: Campaign, rows, per: dict) -> list[dict]:
    """The claims of ``camp`` from its ``rows`` and ``per`` (summary's per-controller statistics)."""
    out = []
    if "scaling" in camp.figures and summary.sweep_key(camp) == "c":
        out += _fixed_time(camp, rows, per)
    if "ecdf" in camp.figures and "proposed" in per:
        out += [_fastest(camp, rows), _late_exits(camp, rows)]
    if "pareto" in camp.figures and "proposed" in per and camp.grid:
        out.append(_pareto(camp, per))
    if "observers" in camp.figures and "proposed" in per and camp.grid:
        out += _observers(camp, per)
    if "sensing" in camp.figures and "proposed" in per:
        out.append(_chattering(camp, rows))
    return out


def _mk(camp: Campaign, id_: str, controller: str, verdict: str, stat: dict, text: str, words: str) -> dict:
    return claim(id_, controller, camp.robot.name, camp.name, verdict, stat, text, words)


def _horizon(camp: Campaign) -> float:
    return float(camp.base["horizon"])


def limited(camp: Campaign) -> bool:
    """Whether the campaign's scenario has a finite torque limit on some joint (SPEC §9)."""
    return any(math.isfinite(v) for v in camp.scenario.tau_max)


def _fixed_time(camp: Campaign, rows, per: dict) -> list[dict]:
    lim = limited(camp)
    H = _horizon(camp)
    if lim:
        curves = {c: ([p["c"] for p in per[c]["sweep"]],
                      [math.nan if p["settling_worst"] is None else p["settling_worst"] for p in per[c]["sweep"]])
                  for c in per}
        res = fixed_time.judge(curves, H, camp.base["h"], lim)
    else:
        res = fixed_time.judge_scaling(direction_curves(camp, rows), ideal_sweep(camp), H, camp.base["h"])
    id_ = "fixed_time_limited" if lim else "fixed_time"
    text = ("{c}: with torque limits, settling time against c (practical effect; no law is fixed-time)" if lim
            else "{c}: settling time levels off as the initial error c grows (fixed time)")
    out = []
    for c, (v, stat, why) in res.items():
        pts = per[c]["sweep"]
        if lim:
            pts = [p for p in pts if p["c"] >= max(q["c"] for q in pts) / 10 * (1 - 1e-9)]
        Ts = ", ".join(f"{fmt(p['c'], 3)}: {fmt(_t(p['settling_worst'], H), 3)}" for p in pts)
        out.append(_mk(camp, id_, c, v, stat, text.format(c=c), f"{why}; worst T (s) at c (rad) {Ts}"))
    return out


def direction_curves(camp: Campaign, rows) -> dict:
    """{controller: (c values, [[worst-joint settling time of each draw] per c])}, NaN = not settled."""
    out = {}
    for c in camp.controllers:
        r = rows[rows.controller == c].sort_values("run")
        T = worst(r, "settling_time")
        cs = sorted(set(r["c"].tolist()))
        by = {(x, s): t for x, s, t in zip(r["c"].tolist(), r["sample"].tolist(), T.tolist())}
        out[c] = (cs, [[by[(x, s)] for s in range(camp.samples)] for x in cs])
    return out


def ideal_sweep(camp: Campaign) -> dict:
    """The ideal per-joint loop (runtime.verdicts.ideal_loop) of the campaign's laws at its gains."""
    return ideal_loop.sweep({c: camp.scenario.controller_values(c) for c in camp.controllers},
                            tol=camp.base.get("settle_tol", 1e-3))


def _t(v, horizon):
    return above(horizon) if v is None else v


def _times(camp: Campaign, rows, c: str, metric: str) -> np.ndarray:
    r = rows[rows.controller == c].sort_values("run")
    return worst(r, metric)


def _fastest(camp: Campaign, rows) -> dict:
    H, h = _horizon(camp), camp.base["h"]
    tol = camp.base.get("settle_tol", 1e-3)
    stat, words, verdicts = {}, [], []
    for metric, x in (("settling_time", tol), ("settling_time_1e-2", 1e-2)):
        T = {c: _times(camp, rows, c, metric) for c in camp.controllers}
        v, against = paired.versus(T, H, h)
        verdicts.append(v)
        stat[tol_text(x)] = {"verdict": v, "against": against,
                          "summary": {c: censored.summary(T[c], H) for c in camp.controllers}}
        words.append(f"at {tol_text(x)} rad {v}: " + ", ".join(f"{c} {paired.text(r)}" for c, r in against.items()))
    return _mk(camp, "fastest_settling", "proposed", combine(verdicts), {"samples": camp.n_runs, "thresholds": stat},
               f"settles faster than every other law ({paired.method_text(camp.n_runs, len(camp.controllers) - 1)})",
               "; ".join(words))


def _chattering(camp: Campaign, rows) -> dict:
    """The proposed law's high-pass chattering (chattering_hp, worst joint) against every other
    law's, paired over the runs (the grid points of a sensing campaign), by the settling-time rule:
    lower beyond the 1 % tie band against each opponent; a diverged run (NaN) is worse than any."""
    C = {c: _times(camp, rows, c, "chattering_hp") for c in camp.controllers}
    finite = np.concatenate([v[np.isfinite(v)] for v in C.values()])
    top = float(finite.max()) if finite.size else 1.0
    v, against = paired.versus(C, top, top * 1e-9)            # values floored at 1e-9 of the largest
    stat = {"samples": camp.n_runs, "against": against, "median": {c: _median(C[c]) for c in camp.controllers}}
    return _mk(camp, "chattering", "proposed", v, stat,
               f"chatters less than every other law (chattering_hp, worst joint; {paired.method_text(camp.n_runs, len(camp.controllers) - 1)})",
               "median chattering_hp (N m): " + ", ".join(f"{c} {fmt(m)}" for c, m in stat["median"].items())
               + "; ratio proposed/other ('faster' = lower): " + ", ".join(f"{c} {paired.text(r)}" for c, r in against.items()))


def _median(v: np.ndarray) -> float | None:
    f = v[np.isfinite(v)]
    return float(np.median(f)) if f.size else None


def _late_exits(camp: Campaign, rows) -> dict:
    """Runs that reached 1e-2 rad in the first half but were outside the settling band (1e-3 rad)
    in the second half: the steady error, not the convergence, sets their settling time."""
    half = _horizon(camp) / 2
    frac, late_of = {}, {}
    for c in camp.controllers:
        t1, t2 = _times(camp, rows, c, "settling_time"), _times(camp, rows, c, "settling_time_1e-2")
        late = (t2 <= half) & ~(t1 <= half)              # NaN (censored) counts as after the half
        late_of[c] = late
        frac[c] = float(late.mean())
    v = smallest(frac, "proposed")
    r = rows[rows.controller == "proposed"].sort_values("run")
    late = late_of["proposed"]
    assoc = {}
    for key, _ in camp.sample:
        x = r[key].to_numpy(float)
        if late.any() and (~late).any():
            p = float(stats.mannwhitneyu(x[late], x[~late]).pvalue)
            assoc[key] = {"late_median": float(np.median(x[late])), "other_median": float(np.median(x[~late])), "p": p}
    for k, ph in paired.holm({k: a["p"] for k, a in assoc.items()}).items():
        assoc[k]["p_holm"] = ph
    strong = sorted(assoc, key=lambda k: assoc[k]["p"])[:3]
    stat = {"half": half, "fraction": frac, "late": {c: int(v.sum()) for c, v in late_of.items()},
            "proposed_inputs": assoc}
    return _mk(camp, "tracking_accuracy", "proposed", v, stat,
               "higher tracking accuracy: fewest late exits from the settling band",
               "share of runs settled to 1e-2 rad by " f"{half:g} s but outside 1e-3 rad after it: "
               + ", ".join(f"{c} {100 * f:.1f} %" for c, f in frac.items())
               + (f"; proposed's late runs against the others (median, Mann-Whitney p Holm-adjusted over the {len(assoc)} "
                  "sampled inputs): " if assoc else "; the proposed law has no late runs (or only late runs) to compare")
               + ", ".join(f"{k} {assoc[k]['late_median']:.3g} vs {assoc[k]['other_median']:.3g} (p = {assoc[k]['p_holm']:.2g})"
                           for k in strong))


def _pareto(camp: Campaign, per: dict) -> dict:
    H = _horizon(camp)
    lim = sorted(set(camp.scenario.tau_max))
    if len(lim) > 1:
        raise ValueError("not yet: a pareto campaign on joints with different torque limits (the peak "
                                  "torque would have to be a share of each joint's limit)")
    measure = ("peak torque = max over joints of peak abs(tau), N m" + (f" (every joint's limit is {lim[0]:g} N m, so "
               "this orders points as the share of the limit does)" if math.isfinite(lim[0]) else " (no limits)"))
    pts = {c: [(p["peak_tau"], math.inf if p["settling_worst"] is None else p["settling_worst"]) for p in per[c]["sweep"]
               if p["peak_tau"] is not None] for c in per}
    claimed = dominance.front(pts["proposed"])
    hits = dominance.beaten(claimed, {c: [q for q in v if math.isfinite(q[1])] for c, v in pts.items() if c != "proposed"})
    sat = {c: {(p["peak_tau"], p["settling_worst"]): p["time_saturated"] for p in per[c]["sweep"]} for c in per}
    for d in hits:
        d["time_saturated"] = sat[d["law"]].get(tuple(d["point"]))
        d["beats_time_saturated"] = sat["proposed"].get(tuple(d["beats"]))
    laws = sorted({d["law"] for d in hits}, key=list(per).index)
    stat = {"objectives": ["peak_tau", "settling_worst"], "front": [list(p) for p in claimed], "dominated_by": hits,
            "horizon": H}
    words = "; ".join(f"{d['law']} {fmt(d['point'][1])} s at {fmt(d['point'][0])} N m (at the limit "
                      f"{fmt(d['time_saturated'], 3)} s) beats {fmt(d['beats'][1])} s at {fmt(d['beats'][0])} N m"
                      for d in hits[:6])
    return _mk(camp, "pareto", "proposed", "no" if hits else "yes", stat,
               "no other law reaches a lower worst settling time at the same or lower peak torque",
               f"{measure}; front points of proposed dominated by {', '.join(laws) or 'none'} ({len(hits)} pairs, "
               "1 % tolerance)" + (f": {words}" if words else ""))


def _observers(camp: Campaign, per: dict) -> list[dict]:
    at1 = {c: (summary.at_default(camp, per[c]["sweep"]) or {}).get("observer_rms") for c in per}
    at1 = {c: math.nan if v is None else v for c, v in at1.items()}
    pts = {c: [(p["chattering_hp"], p["observer_rms"]) for p in per[c]["sweep"]] for c in per}
    claimed = dominance.front(pts["proposed"])
    hits = dominance.beaten(claimed, {c: dominance.front(v) for c, v in pts.items() if c != "proposed"})
    laws = sorted({d["law"] for d in hits}, key=list(per).index)
    n = camp.samples
    few = n < MIN_SAMPLES
    note = (f"; {n} runs per observer and grid point (medians of observer RMS error and chattering_hp): fewer than "
            f"the {MIN_SAMPLES} a yes/no needs" if few else f"; medians over {n} runs per grid point")
    return [_mk(camp, "observer_accuracy", "proposed", "inconclusive" if few else smallest(at1, "proposed"),
                {"observer_rms_at_default": at1, "samples": n, "min_samples": MIN_SAMPLES},
                "at the default gains the AFTDO has the smallest observer RMS error",
                "observer RMS error (rad/s², median) at the default gains: "
                + ", ".join(f"{c} {fmt(v)}" for c, v in at1.items()) + note),
            _mk(camp, "observer_tradeoff", "proposed", "inconclusive" if few else ("no" if hits else "yes"),
                {"objectives": ["chattering_hp", "observer_rms"], "front": [list(p) for p in claimed], "dominated_by": hits,
                 "samples": n, "min_samples": MIN_SAMPLES},
                "no other observer is more accurate at no more chattering than the AFTDO somewhere on its sweep",
                f"AFTDO front points (chattering_hp N m, observer RMS rad/s²) dominated by {', '.join(laws) or 'none'} "
                f"({len(hits)} pairs, 1 % tolerance)" + note)]
