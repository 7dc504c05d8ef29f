"""Paired comparison of two laws run on the same samples (SPEC §12, docs/verdicts.md).

Law A is faster than B when the interval of the median over samples of T_A / T_B lies below
0.99, slower when above 1.01, a tie within [0.99, 1.01], inconclusive otherwise. A censored run
(not settled by the horizon, NaN) is slower than any settled one: its ratio to a settled run is
inf (0 the other way round), two censored runs tie (ratio 1).

With ``m`` opponents compared at once the intervals are simultaneous: each at 1 - 0.05/m
(Bonferroni), so that every conclusion drawn from the m of them holds at the family's 95 %.
Below BOOTSTRAP_MIN samples a bootstrap of a median is not trusted (five values have only a few
distinct resampled medians): the comparison is then the exact sign test (:func:`sign_test`),
Holm-corrected over the opponents by :func:`holm_outcomes`.

The interval is scipy.stats.bootstrap's percentile interval with ``paired=True`` (the samples are
resampled as pairs), seeded. It is computed on log T with a censored run at log(H) + CENSORED_LOG,
so that the ratios stay finite while bootstrapping; a bound that only a censored pair can reach is
reported as inf (or 0). Times are floored at ``floor`` (the sampling step) so that a run that never
left the band (T = 0) has a finite ratio.
"""
from __future__ import annotations

import math

import numpy as np

from .rules import MIN_SAMPLES

TIE_BAND = (0.99, 1.01)
CONFIDENCE = 0.95
ALPHA = 1 - CONFIDENCE
BOOTSTRAP_MIN = 20         # samples below which the exact sign test replaces the bootstrap
RESAMPLES = 9999
SEED = 20240
CENSORED_LOG = 40.0          # a censored run at H e^40: beyond any settled ratio (H/floor < e^20 here)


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


def compare(a, b, horizon: float, floor: float, seed: int = SEED, m: int = 1) -> dict:
    """Paired comparison of settling times ``a`` (law A) and ``b`` (law B) over the same samples
    (NaN/None = censored), one of ``m`` opponents. Returns {"n", "censored_a", "censored_b",
    "median_ratio", "ci", "confidence", "test", "outcome"} (ratios T_A / T_B; inf as the string
    "inf" so that the dict is JSON-able); below BOOTSTRAP_MIN samples the sign test's counts and
    p values instead of "ci" (its outcome is set by :func:`holm_outcomes`)."""
    la, lb = _log_times(a, horizon, floor), _log_times(b, horizon, floor)
    if la.shape != lb.shape:
        raise ValueError(f"paired samples differ in number ({la.size} and {lb.size})")
    reach = math.log(horizon / floor) + 1.0          # largest |log ratio| of two settled runs, and a margin
    out = {"n": int(la.size), "censored_a": int(np.isnan(np.asarray(a, float)).sum()),
           "censored_b": int(np.isnan(np.asarray(b, float)).sum())}
    if la.size < 2:
        return {**out, "median_ratio": None, "ci": None, "test": None, "outcome": "inconclusive"}
    med = float(np.median(la - lb))
    if la.size < BOOTSTRAP_MIN:
        return {**out, "median_ratio": _json(_ratio(med, reach)), "ci": None, "test": "sign",
                **sign_test(la - lb), "outcome": "inconclusive"}
    level = 1 - ALPHA / m
    from scipy import stats         # here, not at the top: it takes half a second to import, and every ftsmc
                                    # simulate or compare imports this module
    res = stats.bootstrap((la, lb), lambda x, y, axis: np.median(x - y, axis=axis), paired=True,
                          vectorized=True, n_resamples=RESAMPLES, batch=1000, confidence_level=level,
                          method="percentile", random_state=np.random.default_rng(seed))
    lo, hi = (_ratio(float(v), reach) for v in (res.confidence_interval.low, res.confidence_interval.high))
    return {**out, "median_ratio": _json(_ratio(med, reach)), "ci": [_json(lo), _json(hi)], "confidence": level,
            "test": "bootstrap", "outcome": outcome(lo, hi)}


def sign_test(log_ratios) -> dict:
    """Exact sign tests of the median ratio against the tie band: one-sided p of "faster" (median
    below 0.99: the number of ratios below it, Binomial(n, 1/2)), of "slower" (above 1.01) and of
    "tie" (inside: the larger p of the two one-sided tests, TOST)."""
    from scipy import stats         # imported here: see compare()
    r = np.exp(np.asarray(log_ratios, float))
    n = int(r.size)
    tail = lambda k: float(stats.binom.sf(k - 1, n, 0.5))        # noqa: E731  P(Bin(n, 1/2) >= k)
    below, above = int((r < TIE_BAND[0]).sum()), int((r > TIE_BAND[1]).sum())
    p = {"faster": tail(below), "slower": tail(above),
         "tie": max(tail(int((r <= TIE_BAND[1]).sum())), tail(int((r >= TIE_BAND[0]).sum())))}
    return {"counts": {"faster": below, "slower": above, "tie": n - below - above}, "p": p}


def holm(p: dict) -> dict:
    """Holm's step-down adjusted p values of a family {name: p} (monotone, capped at 1)."""
    order = sorted(p, key=lambda k: (p[k], k))
    out, run = {}, 0.0
    for i, k in enumerate(order):
        run = max(run, min(1.0, (len(order) - i) * p[k]))
        out[k] = run
    return out


def holm_outcomes(against: dict) -> dict:
    """Set the outcome of each sign-test comparison of ``against`` ({opponent: compare result})
    from Holm-adjusted p values over the opponents, per outcome (faster, slower, tie), at 0.05."""
    tested = {k: r for k, r in against.items() if r.get("test") == "sign"}
    for kind in ("faster", "slower", "tie"):
        adj = holm({k: r["p"][kind] for k, r in tested.items()})
        for k, r in tested.items():
            r.setdefault("p_holm", {})[kind] = adj[k]
            if adj[k] <= ALPHA:
                r["outcome"] = kind
    return against


def every(outcomes) -> str:
    """"A is faster than every opponent": yes when faster than each, no as soon as one opponent is
    tied or faster (A slower), inconclusive otherwise."""
    outcomes = list(outcomes)
    if outcomes and all(o == "faster" for o in outcomes):
        return "yes"
    if any(o in ("tie", "slower") for o in outcomes):
        return "no"
    return "inconclusive"


def _json(v: float):
    return "inf" if math.isinf(v) else v


def text(r: dict) -> str:
    """'0.9912 [0.9871, 0.995] faster' for the evidence columns (the sign test: '0.9912, 5/0/0 of 5
    faster/tie/slower, Holm p 0.19 inconclusive'), with the censored runs of either law when there
    are any ('(not settled: 0 / 5 of 5)')."""
    f = lambda v: v if isinstance(v, str) else f"{v:.4g}"      # noqa: E731
    cens = (f" (not settled: {r['censored_a']} / {r['censored_b']} of {r['n']})"
            if r["censored_a"] or r["censored_b"] else "")
    if r.get("test") == "sign":
        k, p = r["counts"], r.get("p_holm", r["p"])
        best = min(p.values())
        return (f"{f(r['median_ratio'])}, {k['faster']}/{k['tie']}/{k['slower']} faster/tie/slower, "
                f"least Holm p {best:.2g} {r['outcome']}{cens}")
    if r["ci"] is None:
        return f"n = {r['n']}: inconclusive"
    return f"{f(r['median_ratio'])} [{f(r['ci'][0])}, {f(r['ci'][1])}] {r['outcome']}{cens}"


def versus(T: dict, horizon: float, floor: float, key: str = "proposed") -> tuple[str, dict]:
    """``key`` against every other law of ``T`` ({law: settling times over the same samples}):
    (:func:`every` verdict, {opponent: compare result}) with the multiplicity rule of the module
    docstring."""
    opp = [c for c in T if c != key]
    against = holm_outcomes({c: compare(T[key], T[c], horizon, floor, m=len(opp)) for c in opp})
    return every(r["outcome"] for r in against.values()), against


def method_text(n: int, m: int) -> str:
    """How :func:`versus` compared n samples with m opponents, for a claim's text (no opponent:
    nothing was compared, and :func:`every` says inconclusive)."""
    if m < 1:
        return f"{n} samples and no other law in the comparison: nothing to compare with"
    if n < BOOTSTRAP_MIN:
        few = (f"; with {n} cases the least Holm p is {m}/2^{n} = {m / 2 ** n:.2g} > {ALPHA:g}: they cannot decide "
               f"(a yes/no needs at least {MIN_SAMPLES} samples)" if m / 2 ** n > ALPHA else "")
        return (f"paired over the {n} cases: exact sign tests of the median T_proposed/T_other against the 1 % tie "
                f"band, Holm over the {m} opponents; no as soon as one opponent ties or is faster{few}")
    return (f"paired over {n} samples: median T_proposed/T_other, simultaneous 95 % bootstrap intervals "
            f"(each at {1 - ALPHA / m:.4g}, Bonferroni over the {m} opponents); no as soon as one opponent ties or is faster")
