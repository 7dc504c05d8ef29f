"""Least-squares fits that give the same bits on any CPU: closed-form sums in pure Python
(``math.fsum``, exactly rounded, so the order of the data does not matter) and one-dimensional
searches in pure Python, never a BLAS or LAPACK kernel (whose rounding depends on the CPU:
issue 27 row 25, ``np.polyfit`` gave slopes differing in the last bit on an AMD and an Intel
machine).

- :func:`line`: ordinary least squares y = a + b u;
- :func:`forms`: the settling-time curve T(c) fitted by three forms and ranked by AICc (the
  fixed-time test, docs/verdicts.md): saturating T_inf - K c^(-alpha) (alpha > 0, K > 0),
  logarithmic a + b ln c, power law A c^p.
"""
from __future__ import annotations

import math

AICC_APART = 10.0
"""The best form is told apart from another when their AICc differ by at least this (Burnham and
Anderson: a difference above 10 leaves the other form essentially no support)."""

ALPHA = (1e-3, 5.0)        # search range of the saturating form's exponent
POWER = (-1.0, 3.0)        # search range of the power law's exponent
GRID = 400                 # points of the coarse search (log-spaced for alpha), then golden refinement


def line(u, y) -> tuple[float, float, float]:
    """(a, b, residual sum of squares) of y = a + b u by ordinary least squares (fsum)."""
    u, y = [float(v) for v in u], [float(v) for v in y]
    n = len(u)
    if n < 2 or len(y) != n:
        raise ValueError(f"a line needs at least 2 paired points (got {n} and {len(y)})")
    mu, my = math.fsum(u) / n, math.fsum(y) / n
    suu = math.fsum((v - mu) ** 2 for v in u)
    if suu == 0:
        raise ValueError("a line needs at least 2 distinct abscissae")
    b = math.fsum((v - mu) * (w - my) for v, w in zip(u, y)) / suu
    a = my - b * mu
    return a, b, math.fsum((w - a - b * v) ** 2 for v, w in zip(u, y))


def slope(u, y) -> float:
    return line(u, y)[1]


def _through_origin(z, y) -> tuple[float, float]:
    """(A, RSS) of y = A z."""
    szz = math.fsum(v * v for v in z)
    A = math.fsum(v * w for v, w in zip(z, y)) / szz
    return A, math.fsum((w - A * v) ** 2 for v, w in zip(z, y))


def _minimise(f, lo: float, hi: float) -> float:
    """argmin of f over [lo, hi]: the best of GRID points, then golden-section refinement between
    its neighbours (pure Python: the same steps on any machine)."""
    xs = [lo + (hi - lo) * i / (GRID - 1) for i in range(GRID)]
    fs = [f(x) for x in xs]
    i = min(range(GRID), key=lambda j: (fs[j], j))
    a, b = xs[max(i - 1, 0)], xs[min(i + 1, GRID - 1)]
    g = (math.sqrt(5) - 1) / 2
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(80):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    best = min(((fs[i], xs[i]), (fc, c), (fd, d)))
    return best[1]


def _aicc(rss: float, n: int, k: int, floor: float) -> float:
    """AICc of a least-squares fit with k parameters (and the variance): n ln(RSS/n) + 2K +
    2K(K+1)/(n-K-1), K = k + 1; RSS floored at ``floor`` (the data's own precision)."""
    K = k + 1
    return n * math.log(max(rss, floor) / n) + 2 * K + 2 * K * (K + 1) / (n - K - 1)


def forms(c, T, precision: float) -> dict:
    """Fits of T(c) by the three forms, their AICc and the ranking: {"saturating": {...},
    "log": {...}, "power": {...}, "best", "apart" (AICc gap from the best to the next), "n"}.
    ``precision``: the absolute precision of T (RSS is floored at n precision^2, so that forms
    that fit to within it tie)."""
    c, T = [float(v) for v in c], [float(v) for v in T]
    n = len(c)
    if n < 6:
        raise ValueError(f"comparing three forms needs at least 6 points (got {n})")
    floor = n * precision ** 2
    lnc = [math.log(v) for v in c]
    # saturating: T = T_inf - K c^(-alpha); for fixed alpha a line in z = c^(-alpha) with slope -K
    def sat_rss(la):
        a, b, rss = line([math.exp(-math.exp(la) * v) for v in lnc], T)
        return rss if b < 0 else math.inf        # K = -b must be positive (a rising, bounded curve)
    la = _minimise(sat_rss, math.log(ALPHA[0]), math.log(ALPHA[1]))
    alpha = math.exp(la)
    t_inf, b, rss_s = line([math.exp(-alpha * v) for v in lnc], T)
    sat = {"T_inf": t_inf, "K": -b, "alpha": alpha, "rss": rss_s, "valid": b < 0}
    a, b, rss_l = line(lnc, T)
    log = {"a": a, "b_per_decade": b * math.log(10), "rss": rss_l}
    p = _minimise(lambda p: _through_origin([math.exp(p * v) for v in lnc], T)[1], *POWER)
    A, rss_p = _through_origin([math.exp(p * v) for v in lnc], T)
    power = {"A": A, "p": p, "rss": rss_p}
    out = {"saturating": sat, "log": log, "power": power, "n": n}
    for name, k in (("saturating", 3), ("log", 2), ("power", 2)):
        ok = name != "saturating" or sat["valid"]
        out[name]["aicc"] = _aicc(out[name]["rss"], n, k, floor) if ok else math.inf
    ranked = sorted(("saturating", "log", "power"), key=lambda f: out[f]["aicc"])
    out["best"] = ranked[0]
    out["apart"] = out[ranked[1]]["aicc"] - out[ranked[0]]["aicc"]
    return out
