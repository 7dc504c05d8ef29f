"""Paired comparison of two laws run on the same samples (SPEC §12).

Law A is faster than B when the 95 % bootstrap interval of the median over samples of T_A / T_B
lies below 0.99, slower when above 1.01, a tie within [0.99, 1.01], inconclusive otherwise. A
censored run (not settled by the horizon, NaN) is slower than any settled one: its ratio to a
settled run is inf (0 the other way round), two censored runs tie (ratio 1).

The interval is scipy.stats.bootstrap's percentile interval with ``paired=True`` (the samples are
resampled as pairs), seeded. It is computed on log T with a censored run at log(H) + CENSORED_LOG,
so that the ratios stay finite while bootstrapping; a bound that only a censored pair can reach is
reported as inf (or 0). Times are floored at ``floor`` (the sampling step) so that a run that never
left the band (T = 0) has a finite ratio.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats

TIE_BAND = (0.99, 1.01)
CONFIDENCE = 0.95
RESAMPLES = 9999
SEED = 20240
CENSORED_LOG = 40.0          # a censored run at H e^40: beyond any settled ratio (H/floor < e^20 here)
OUTCOME_VERDICT = {"faster": "yes", "tie": "tie", "slower": "no", "inconclusive": "inconclusive"}


def _log_times(t, horizon: float, floor: float) -> np.ndarray:
    t = np.asarray([np.nan if v is None else v for v in t], float)
    out = np.log(np.maximum(t, floor))
    out[~np.isfinite(t)] = math.log(horizon) + CENSORED_LOG
    return out


def _ratio(log_r: float, reach: float) -> float:
    """exp(log_r), with values only a censored pair produces as inf / 0."""
    if log_r > reach:
        return math.inf
    return 0.0 if log_r < -reach else math.exp(log_r)


def outcome(lo: float, hi: float) -> str:
    """faster / slower / tie / inconclusive from the interval of the median ratio."""
    if hi < TIE_BAND[0]:
        return "faster"
    if lo > TIE_BAND[1]:
        return "slower"
    if lo >= TIE_BAND[0] and hi <= TIE_BAND[1]:
        return "tie"
    return "inconclusive"


def compare(a, b, horizon: float, floor: float, seed: int = SEED) -> dict:
    """Paired comparison of settling times ``a`` (law A) and ``b`` (law B) over the same samples
    (NaN/None = censored). Returns {"n", "censored_a", "censored_b", "median_ratio", "ci", "outcome"}
    (ratios T_A / T_B; inf as the string "inf" so that the dict is JSON-able)."""
    la, lb = _log_times(a, horizon, floor), _log_times(b, horizon, floor)
    if la.shape != lb.shape:
        raise ValueError(f"paired samples differ in number ({la.size} and {lb.size})")
    reach = math.log(horizon / floor) + 1.0          # largest |log ratio| of two settled runs, and a margin
    out = {"n": int(la.size), "censored_a": int(np.isnan(np.asarray(a, float)).sum()),
           "censored_b": int(np.isnan(np.asarray(b, float)).sum())}
    if la.size < 2:
        return {**out, "median_ratio": None, "ci": None, "outcome": "inconclusive"}
    med = float(np.median(la - lb))
    res = stats.bootstrap((la, lb), lambda x, y, axis: np.median(x - y, axis=axis), paired=True,
                          vectorized=True, n_resamples=RESAMPLES, batch=1000, confidence_level=CONFIDENCE,
                          method="percentile", random_state=np.random.default_rng(seed))
    lo, hi = (_ratio(float(v), reach) for v in (res.confidence_interval.low, res.confidence_interval.high))
    return {**out, "median_ratio": _json(_ratio(med, reach)), "ci": [_json(lo), _json(hi)], "outcome": outcome(lo, hi)}


def _json(v: float):
    return "inf" if math.isinf(v) else v


def text(r: dict) -> str:
    """'0.9912 [0.9871, 0.995] faster' for the evidence columns, with the censored runs of either
    law when there are any ('(not settled: 0 / 5 of 5)')."""
    if r["ci"] is None:
        return f"n = {r['n']}: inconclusive"
    f = lambda v: v if isinstance(v, str) else f"{v:.4g}"      # noqa: E731
    cens = (f" (not settled: {r['censored_a']} / {r['censored_b']} of {r['n']})"
            if r["censored_a"] or r["censored_b"] else "")
    return f"{f(r['median_ratio'])} [{f(r['ci'][0])}, {f(r['ci'][1])}] {r['outcome']}{cens}"
