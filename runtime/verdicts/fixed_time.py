"""The fixed-time test of SPEC §12 on a scaling campaign (initial error q(0) = qd(0) + c d).

Per law, the worst settling time T(c) at each c and the least-squares slope of log10 T against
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

LEVELLED, GROWING = 0.05, 0.25
FINITE_TIME = ("ntsmc", "ntsmc_bl")       # laws whose settling time grows without bound with the error
DECADES = 2.0


def top_decade_slope(c, worst, horizon: float, floor: float) -> dict:
    """{"slope", "kind": exact | lower bound | unknown, "c": [...], "T": [...]} over the top decade;
    ``worst`` NaN = censored (beyond the horizon)."""
    c, T = np.asarray(c, float), np.asarray(worst, float)
    top = c >= c.max() / 10 * (1 - 1e-9)
    x, y = np.log10(c[top]), T[top]
    cens = ~np.isfinite(y)
    out = {"c": c[top].tolist(), "T": [None if v else float(t) for t, v in zip(y, cens)]}
    if x.size < 2:
        return {**out, "slope": None, "kind": "unknown"}
    if cens.any() and (x[cens] < x.mean()).any():
        return {**out, "slope": None, "kind": "unknown"}
    logT = np.log10(np.maximum(np.where(cens, horizon, y), floor))
    slope = float(np.polyfit(x, logT, 1)[0])
    return {**out, "slope": slope, "kind": "lower bound" if cens.any() else "exact"}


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
