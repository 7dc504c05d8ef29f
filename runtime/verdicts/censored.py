"""Settling times as right-censored data (SPEC §12): a run not settled by the horizon (or diverged)
has a settling time greater than the horizon, never a dropped one.

The estimator is Kaplan-Meier (``scipy.stats.ecdf`` of ``scipy.stats.CensoredData``); the
q-quantile is the smallest settled time t with F(t) >= q, and a quantile the settled runs do not
reach is reported as "> H" (H the horizon). With every censored run at H, as here, Kaplan-Meier
equals the empirical CDF with the censored runs counted above every settled one.
"""
from __future__ import annotations

import numpy as np

from .rules import above

QUANTILES = {"median": 0.5, "p90": 0.9, "max": 1.0}


def split(times) -> tuple[np.ndarray, int]:
    """(settled times, number censored) of an array where NaN/None = not settled."""
    t = np.asarray([np.nan if v is None else v for v in np.ravel(times)], float)
    return t[np.isfinite(t)], int((~np.isfinite(t)).sum())


def km(times, horizon: float):
    """The Kaplan-Meier estimate (scipy ``ECDFResult``) of settling times censored at ``horizon``;
    None when there are no runs."""
    from scipy import stats         # here, not at the top: half a second to import, and every ftsmc simulate
                                    # imports this package
    settled, n_cens = split(times)
    if not settled.size and not n_cens:
        return None
    if settled.size and settled.max() >= horizon:
        raise ValueError(f"a settled time {settled.max():g} s is not below the horizon {horizon:g} s")
    return stats.ecdf(stats.CensoredData(uncensored=settled, right=np.full(n_cens, float(horizon))))


def quantile(times, q: float, horizon: float):
    """The q-quantile of the settling time: a float, the string '> H' when it lies beyond the last
    settled run, or None without runs."""
    res = km(times, horizon)
    if res is None:
        return None
    t, f = res.cdf.quantiles, res.cdf.probabilities
    ok = (f >= q - 1e-12) & (t < horizon)
    return float(t[ok][0]) if ok.any() else above(horizon)


def summary(times, horizon: float) -> dict:
    """{"runs", "censored", "median", "p90", "max"} (quantiles as :func:`quantile`)."""
    settled, n_cens = split(times)
    out = {"runs": int(settled.size + n_cens), "censored": n_cens}
    out.update({k: quantile(times, q, horizon) for k, q in QUANTILES.items()})
    return out


def curve(times, horizon: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, F(t)) steps of the Kaplan-Meier CDF up to the last settled run (for ECDF figures)."""
    res = km(times, horizon)
    if res is None:
        return np.zeros(0), np.zeros(0)
    t, f = res.cdf.quantiles, res.cdf.probabilities
    keep = t < horizon
    return t[keep], f[keep]


def number(v) -> float:
    """A quantile of :func:`summary` as a float for sorting and plotting ('> H' -> inf)."""
    if v is None:
        return np.nan
    return np.inf if isinstance(v, str) else float(v)
