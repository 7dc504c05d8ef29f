"""The fixed-time test on a scaling campaign (initial error q(0) = qd(0) + c d; the project's rule,
docs/verdicts.md, which replaces SPEC §12's slope rule).

Without torque limits (``judge_scaling``), two readings per law, then one verdict:

- **Ideal loop** (runtime.verdicts.ideal_loop: exact model, perfect observer, continuous time,
  initial errors 1 to 1e5 rad): over its top FIT_DECADES decades the curve T(x) is fitted by a
  saturating T_inf - K x^(-alpha), a logarithmic a + b ln x and a power law A x^p, ranked by AICc
  (runtime.verdicts.fits). "no" when the power law is best, told apart (AICc gap >= 10), with
  p > 0, or when T exceeds the law's uniform bound of SPEC §4; "yes" when the saturating form is
  best and told apart, T rises by less than EPS per decade over each of the top TOP_DECADES
  decades, and T stays below the bound where the law has one; otherwise "cannot be told apart".
- **Arm** (the campaign's rows): per direction d the curve T_d(c) over the top decade of c, its
  log-log slope and its rise per decade; their mean over directions with a 95 % percentile
  bootstrap interval (seeded), and per-direction differences to the proposed law (paired). "no"
  when the slope's interval lies above GROWING (growth at least like c^0.25 in every direction's
  mean); it needs MIN_DIRECTIONS directions.

Verdict: "no" if either reading says "no" (naming it); "yes" if the ideal loop says "yes" and the
arm does not say "no"; otherwise "cannot be told apart" over the ranges stated. proposed, ftdo, sto
and ndo share one ideal loop (the observer does not enter it): the arm judges their observers.

With torque limits (``judge``, scaling_limits; SPEC §12's rule): per law, the worst settling time T(c) at each c and the least-squares slope of log10 T against
log10 c over the top decade (c >= c_max / 10). "yes" (levelled off) when the slope is below
0.05; "no" when it is above 0.25, or not below that of the finite-time reference law on the same
samples; "inconclusive" in between. The c of the campaign must span at least two decades, and a
"yes" needs the finite-time laws to fail (slope above 0.25): otherwise the range of c cannot
separate the laws and the verdict is "inconclusive", saying so (a finite-time law never gets "yes"). With torque limits no law is fixed-time: the slope
measures the practical effect and a "yes" becomes "inconclusive".

A worst time beyond the horizon (some draw did not settle) is censored: replacing it by the
horizon gives a lower bound of the slope when every censored point lies in the upper half of the
decade (the slope's weights are positive there); otherwise the slope is not known.
"""
from __future__ import annotations

import math

import numpy as np

from . import fits

LEVELLED, GROWING = 0.05, 0.25
FINITE_TIME = ("ntsmc", "ntsmc_bl")       # laws whose settling time grows without bound with the error
DECADES = 2.0


def top_decade_slope(c, worst, horizon: float, floor: float) -> dict:
    """{"slope", "kind": exact | lower bound | unknown, "c": [...], "T": [...]} over the top decade;
    ``worst`` NaN = censored (beyond the horizon)."""
    c, T = np.asarray(c, float), np.asarray(worst, float)
    top = c >= c.max() / 10 * (1 - 1e-9)
    x, y = [math.log10(v) for v in c[top]], T[top]
    cens = ~np.isfinite(y)
    out = {"c": c[top].tolist(), "T": [None if v else float(t) for t, v in zip(y, cens)]}
    if len(x) < 2:
        return {**out, "slope": None, "kind": "unknown"}
    mid = math.fsum(x) / len(x)
    if any(xi < mid for xi, ci in zip(x, cens) if ci):
        return {**out, "slope": None, "kind": "unknown"}
    logT = [math.log10(max(horizon if ci else float(t), floor)) for t, ci in zip(y, cens)]
    return {**out, "slope": fits.slope(x, logT), "kind": "lower bound" if cens.any() else "exact"}


def judge(curves: dict, horizon: float, floor: float, limited: bool) -> dict:
    """Verdicts for {law: (c values, worst settling time per c)}: {law: (verdict, statistic, words)}."""
    fits = {law: top_decade_slope(c, T, horizon, floor) for law, (c, T) in curves.items()}
    cs = np.concatenate([np.asarray(c, float) for c, _ in curves.values()])
    span = math.log10(cs.max() / cs.min())
    refs = {law: f for law, f in fits.items() if law in FINITE_TIME}
    ref = refs.get("ntsmc") or next(iter(refs.values()), None)
    weak = [law for law, f in refs.items() if f["slope"] is None or f["slope"] <= GROWING]
    if span < DECADES - 1e-9:
        narrow = f"c spans {span:.2g} decades (< {DECADES:g})"
    else:
        narrow = None
    if not refs:
        separate = "no finite-time law (ntsmc) on the same samples to show that the range separates laws"
    elif weak:
        separate = (f"the range of c cannot separate the laws: the finite-time {', '.join(weak)} has slope "
                    f"{', '.join(_num(refs[w]) for w in weak)} (not above {GROWING:g})")
    else:
        separate = None
    out = {}
    for law, f in fits.items():
        stat = {**f, "decades": span, "limited": limited, "reference_slope": None if ref is None else ref["slope"],
                "reason": narrow or separate}
        s = f["slope"]
        if narrow or s is None:
            v, why = "inconclusive", narrow or "censored below the middle of the top decade: slope unknown"
        elif s > GROWING:
            v, why = "no", f"slope {_num(f)} > {GROWING:g}"
        elif law not in FINITE_TIME and ref is not None and ref["kind"] == "exact" and s >= ref["slope"]:
            v, why = "no", f"slope {_num(f)} not below the finite-time ntsmc's {_num(ref)}"
        elif separate:
            v, why = "inconclusive", f"slope {_num(f)}; {separate}"
        elif s < LEVELLED and f["kind"] == "exact":
            v, why = "yes", f"slope {_num(f)} < {LEVELLED:g}"
        else:
            v, why = "inconclusive", f"slope {_num(f)} between {LEVELLED:g} and {GROWING:g}"
        if limited and v == "yes":
            v, why = "inconclusive", why + "; with torque limits no law is fixed-time"
        out[law] = (v, stat, why)
    return out


def _num(f: dict) -> str:
    if f["slope"] is None:
        return "unknown"
    return (">= " if f["kind"] == "lower bound" else "") + f"{f['slope']:.3g}"


# ----------------------------------------------------------------------------- without torque limits

EPS = 0.1                 # s per decade: the absolute criterion over the top decades of the ideal loop
TOP_DECADES = 2           # ... over each of these
FIT_DECADES = 3           # the forms are fitted over the ideal loop's top decades
PRECISION = 1e-6          # relative precision of an ideal-loop settling time (ideal_loop.S_REL, rounding)
MIN_DIRECTIONS = 8        # directions an arm reading needs for a "no"
RESAMPLES, SEED, CONFIDENCE = 9999, 20241, 0.95
CANNOT = "cannot be told apart"


def _at(xs, T, x):
    """T at the grid value x (None if x is not on the grid)."""
    hit = [t for v, t in zip(xs, T) if abs(v - x) <= 1e-9 * x]
    return hit[0] if hit else None


def ideal_reading(x, T, bound) -> dict:
    """The ideal loop's verdict (module docstring) from its curve T(x) and the law's bound (None:
    none): {"verdict", "why", "range", "fit_range", "forms", "per_decade", "max_T", "bound"}."""
    x_max = max(x)
    top = [(v, t) for v, t in zip(x, T) if v >= x_max / 10 ** FIT_DECADES * (1 - 1e-9)]
    f = fits.forms([v for v, _ in top], [t for _, t in top], PRECISION * max(T))
    rises, spans = [], []
    for k in reversed(range(TOP_DECADES)):        # ascending x
        hi, lo = _at(x, T, x_max / 10 ** k), _at(x, T, x_max / 10 ** (k + 1))
        rises.append(None if hi is None or lo is None else hi - lo)
        spans.append(f"{x_max / 10 ** (k + 1):.0e}-{x_max / 10 ** k:.0e}")
    per_decade = ", ".join(("n/a" if r is None else f"{r:.3g} s") + f" ({sp})" for r, sp in zip(rises, spans))
    out = {"range": [min(x), x_max], "fit_range": [top[0][0], x_max], "forms": _json_forms(f),
           "per_decade": rises, "max_T": max(T), "bound": bound}
    gap = f"AICc gap {f['apart']:.3g}" if math.isfinite(f["apart"]) else "AICc gap inf"
    best = f["best"]
    if bound is not None and max(T) > bound:
        v, why = "no", f"T reaches {max(T):.4g} s > the uniform bound {bound:.4g} s"
    elif best == "power" and f["apart"] >= fits.AICC_APART and f["power"]["p"] > 0:
        v, why = "no", f"power law best (p = {f['power']['p']:.3g}, {gap})"
    elif (best == "saturating" and f["apart"] >= fits.AICC_APART and all(r is not None and r < EPS for r in rises)):
        v, why = "yes", (f"saturating best (T_inf = {f['saturating']['T_inf']:.4g} s, alpha = "
                         f"{f['saturating']['alpha']:.3g}, {gap}), rise per decade {per_decade} < {EPS:g} s")
    else:
        v, why = CANNOT, f"{best} best ({gap}), rise per decade {per_decade}"
    if bound is not None and v != "no":
        why += f", T <= bound {bound:.4g} s"
    return {"verdict": v, "why": why, **out}


def _json_forms(f: dict) -> dict:
    clean = lambda v: None if isinstance(v, float) and not math.isfinite(v) else v     # noqa: E731
    return {k: ({kk: clean(vv) for kk, vv in v.items()} if isinstance(v, dict) else clean(v)) for k, v in f.items()}


def _direction_stats(c, T, horizon: float, floor: float) -> dict:
    """One direction over the top decade: log-log slope (exact / lower bound / unknown, as
    :func:`top_decade_slope`) and rise per decade (s: slope of T against log10 c, censored at the
    horizon: a lower bound under the same condition)."""
    f = top_decade_slope(c, T, horizon, floor)
    rise = None
    if f["slope"] is not None:
        x = [math.log10(v) for v in f["c"]]
        rise = fits.slope(x, [horizon if t is None else t for t in f["T"]])
    return {"slope": f["slope"], "rise": rise, "kind": f["kind"]}


def _boot_mean(values: list[float], seed: int) -> list[float]:
    """95 % percentile bootstrap interval of the mean (resampled with NumPy's seeded generator,
    means by fsum: the same bits on any machine)."""
    n = len(values)
    idx = np.random.default_rng(seed).integers(0, n, (RESAMPLES, n))
    means = sorted(math.fsum(values[i] for i in row) / n for row in idx.tolist())
    q = (1 - CONFIDENCE) / 2
    return [means[int(math.floor(q * (RESAMPLES - 1)))], means[int(math.ceil((1 - q) * (RESAMPLES - 1)))]]


def arm_reading(curves: dict, law: str, horizon: float, floor: float) -> dict:
    """The arm's reading of ``law`` from ``curves`` ({law: (c values, [T per direction] per c)}):
    per-direction slopes and rises, their means and intervals, the paired slope differences to
    the proposed law, and a verdict "no" or CANNOT."""
    c, Td = curves[law]
    per = [_direction_stats(c, [row[d] for row in Td], horizon, floor) for d in range(len(Td[0]))]
    known = [p for p in per if p["slope"] is not None]
    top = [v for v in c if v >= max(c) / 10 * (1 - 1e-9)]
    out = {"range": [min(top), max(top)], "directions": len(per), "known": len(known),
           "lower_bound": any(p["kind"] == "lower bound" for p in known),
           "slope": None, "slope_ci": None, "rise": None, "rise_ci": None, "vs_proposed": None}
    if len(known) < MIN_DIRECTIONS:
        return {**out, "verdict": CANNOT, "why": f"{len(known)} directions with a known slope (< {MIN_DIRECTIONS})"}
    slopes, rises_ = [p["slope"] for p in known], [p["rise"] for p in known]
    out.update(slope=math.fsum(slopes) / len(slopes), slope_ci=_boot_mean(slopes, SEED),
               rise=math.fsum(rises_) / len(rises_), rise_ci=_boot_mean(rises_, SEED + 1))
    if law != "proposed" and "proposed" in curves:
        pc, pT = curves["proposed"]
        pp = [_direction_stats(pc, [row[d] for row in pT], horizon, floor) for d in range(len(pT[0]))]
        diff = [a["slope"] - b["slope"] for a, b in zip(per, pp) if a["slope"] is not None and b["slope"] is not None
                and a["kind"] == "exact" and b["kind"] == "exact"]
        if len(diff) >= MIN_DIRECTIONS:
            out["vs_proposed"] = {"mean": math.fsum(diff) / len(diff), "ci": _boot_mean(diff, SEED + 2)}
    bound = ">= " if out["lower_bound"] else ""
    text = (f"mean per-direction slope {bound}{out['slope']:.3g} [{out['slope_ci'][0]:.3g}, {out['slope_ci'][1]:.3g}], "
            f"rise {bound}{out['rise']:.3g} [{out['rise_ci'][0]:.3g}, {out['rise_ci'][1]:.3g}] s per decade")
    if out["slope_ci"][0] > GROWING:
        return {**out, "verdict": "no", "why": text + f": slope interval above {GROWING:g}"}
    return {**out, "verdict": CANNOT, "why": text}


def judge_scaling(curves: dict, ideal: dict, horizon: float, floor: float) -> dict:
    """Verdicts without torque limits: {law: (verdict, statistic, words)} from the arm's
    per-direction ``curves`` ({law: (c, [[T of each direction] per c])}, NaN = censored) and the
    ideal loop's ``ideal`` ({law: ideal_loop.sweep entry}; a law without one gets none)."""
    out = {}
    for law in curves:
        arm = arm_reading(curves, law, horizon, floor)
        ide = ideal_reading(ideal[law]["x"], ideal[law]["T"], ideal[law]["bound"]) if law in ideal else None
        stat = {"criterion": CRITERION, "arm": arm, "ideal": ide,
                "bound_text": ideal[law]["bound_text"] if law in ideal else None}
        a = f"arm c in [{arm['range'][0]:g}, {arm['range'][1]:g}] rad ({arm['directions']} directions): {arm['why']}"
        if ide:
            beside = ", ".join(f"{v:g}: {_at(ideal[law]['x'], ideal[law]['T'], v):.3g}" for v in curves[law][0]
                               if v >= arm["range"][0] and _at(ideal[law]["x"], ideal[law]["T"], v) is not None)
            i = (f"ideal loop (exact model, perfect observer) fitted over x in [{ide['fit_range'][0]:.0e}, "
                 f"{ide['fit_range'][1]:.0e}] rad: {ide['why']}" + (f"; its T (s) beside the arm's c {beside}" if beside else ""))
        else:
            i = "no ideal loop for this law"
        if arm["verdict"] == "no" or (ide and ide["verdict"] == "no"):
            v = "no"
        elif ide and ide["verdict"] == "yes":
            v = "yes"
        else:
            v = CANNOT
        out[law] = (v, stat, f"{i}; {a}")
    return out


CRITERION = (f"ideal loop: forms by AICc (gap >= {fits.AICC_APART:g}) over its top {FIT_DECADES} decades, rise < {EPS:g} s "
             f"per decade over the top {TOP_DECADES}, T <= the SPEC §4 bound; arm: mean per-direction log-log slope "
             f"over the top decade, 95 % bootstrap interval above {GROWING:g} = no (docs/verdicts.md)")
