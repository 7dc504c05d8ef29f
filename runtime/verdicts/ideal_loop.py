"""The ideal per-joint loop of SPEC §4: exact model, perfect observer (D_hat = D), continuous time.

With N0 = N, B0 = B, G0 = G and D_hat = D, the control law of SPEC §3/§6 makes every joint a
double integrator driven by its own law, independently of the others:

    e1' = e2,   e2' = u_eq(e1, e2) + u_r(s),   s = sigma(e1) + k sig^r(e2)

(sigma, k, r the surface's; u_eq = -sigma'(e1) sig^(2-r)(e2) / (k r)). The observer does not
enter, so proposed, ftdo, sto and ndo share one ideal loop (their observers are judged on the arm,
in the ``scaling`` campaign). From e1(0) = x, e2(0) = 0 (the scaling campaign's q'(0) = qd'(0))
the loop is integrated (scipy ``solve_ivp``, Dormand-Prince RK45, rtol 1e-10) until s is zero to
a relative 1e-7 (S_REL), the end of reaching; every reaching law here (sig^nu1 with nu1 < 1, or sign s) keeps s = 0
from then on, so the sliding phase is the exact one-dimensional motion on the surface,
|e2| = (|sigma(e1)| / k)^(1/r), whose time from |e1| down to the settling threshold is a
quadrature. This is exact in continuous time (no sampling step, so no divergence at large x) and
reaches x = 1e5 rad in seconds. Settling time = last time |e1| > tol.

The values are rounded to ROUND significant digits (far below the integration's 1e-8 accuracy and
above the last bits that a CPU's vector kernels may change), so that what is committed is the same
on any machine.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import integrate, special

ROUND = 9
RTOL = 1e-10
S_REL, S_ABS = 1e-7, 1e-14
"""Reaching ends when |s| <= S_REL |sigma(e1)| + S_ABS: the state is then on the surface to a
relative 1e-7, and its motion is the sliding one to that accuracy (s itself is a difference of
terms of size sigma, known to rtol; s = 0 is approached in finite time but never crossed
numerically by the continuous reaching laws)."""
X_GRID = tuple(float(f"{m}e{k}") for k in range(0, 5) for m in (1, 2, 5)) + (1e5,)
"""Initial errors of the ideal sweep (rad): 1 to 1e5, three per decade."""


def sig(x: float, r: float) -> float:
    return math.copysign(abs(x) ** r, x) if x else 0.0


@dataclass(frozen=True)
class Law:
    """One law's per-joint loop: surface s = sigma(e1) + k sig^r(e2), reaching law u_r(s)."""
    name: str
    sigma: object          # e1 -> sigma(e1), odd, increasing
    dsigma: object         # e1 -> sigma'(e1)
    k: float
    r: float
    u_r: object            # s -> u_r(s)
    bound: float | None    # the uniform settling-time bound of SPEC §4 (None: the law has none)
    bound_text: str
    gains: tuple = ()      # the gains it was made from (laws with the same name and gains are one loop)

    def s(self, e1: float, e2: float) -> float:
        return self.sigma(e1) + self.k * sig(e2, self.r)

    def rhs(self, _t, y):
        e1, e2 = y
        u_eq = -self.dsigma(e1) * sig(e2, 2.0 - self.r) / (self.k * self.r)
        return [e2, u_eq + self.u_r(self.s(e1, e2))]

    def slide_time(self, x: float, tol: float) -> float:
        """Time on s = 0 from |e1| = x down to tol (0 if x <= tol)."""
        if x <= tol:
            return 0.0
        f = lambda y: (self.k / abs(self.sigma(y))) ** (1.0 / self.r)      # noqa: E731  dt/d|e1|
        return _quad(f, tol, x)


def _quad(f, lo: float, hi: float) -> float:
    """Integral over [lo, hi] (hi may be inf), split at the decades from 1e-6 to 1e8 so that
    QUADPACK resolves each scale; a segment up to inf is taken in log x (x = e^t, dx = x dt), where
    an integrand that overflows (x^a beyond 1e308) counts as 0."""
    def g(t):
        try:
            return f(math.exp(t)) * math.exp(t)
        except OverflowError:
            return 0.0
    edges = [lo] + [10.0 ** k for k in range(-6, 9) if lo < 10.0 ** k < hi] + [hi]
    parts = []
    for a, b in zip(edges, edges[1:]):
        if math.isinf(b):
            parts.append(integrate.quad(g, math.log(a), math.inf,
                                        epsabs=0.0, epsrel=1e-11, limit=200)[0])
        else:
            parts.append(integrate.quad(f, a, b, epsabs=0.0, epsrel=1e-11, limit=200)[0])
    return math.fsum(parts)


def least_bound_power(kap1, kap2, nu1, nu2, rho_min=1.0) -> float:
    """Least reaching bound T* (Aldana-López, SPEC §4) of V' <= -rho_min (kap1 2^z1 V^z1 +
    kap2 2^z2 V^z2), V = s^2/2 of one joint (n = 1), z = (1 + nu)/2."""
    p, k = (1 + nu1) / 2, (1 + nu2) / 2
    al, be = rho_min * kap1 * 2 ** p, rho_min * kap2 * 2 ** k
    mp, mk = (1 - p) / (k - p), (k - 1) / (k - p)
    return special.gamma(mp) * special.gamma(mk) / (al * (k - p)) * (al / be) ** mp


def laws(values: dict) -> dict[str, Law]:
    """The ideal loops of the laws of SPEC §6 whose gains ``values`` ({controller: gains}) holds,
    keyed by controller; proposed, ftdo, sto and ndo map to one Law (same surface and reaching)."""
    out = {}
    for c, g in values.items():
        if c in ("proposed", "ftdo", "sto", "ndo"):
            lam1, lam2, a, b = g["lam1"], g["lam2"], g["a"], g["b"]
            kap1, kap2, nu1, nu2 = g["kap1"], g["kap2"], g["nu1"], g["nu2"]
            slide = _quad(lambda x: (lam2 / (math.atan(x) + lam1 * x ** a)) ** (1 / b), 0.0, math.inf)
            reach = least_bound_power(kap1, kap2, nu1, nu2)
            out[c] = Law("surface [40], u_r of [43]-[45]",
                         lambda e, lam1=lam1, a=a: math.atan(e) + lam1 * sig(e, a),
                         lambda e, lam1=lam1, a=a: 1 / (1 + e * e) + lam1 * a * abs(e) ** (a - 1), lam2, b,
                         lambda s, k1=kap1, k2=kap2, n1=nu1, n2=nu2: -k1 * sig(s, n1) - k2 * sig(s, n2),
                         reach + slide, f"T*_reach {reach:.4g} s (rho_min = 1, n = 1) + Ts* {slide:.4g} s",
                         (lam1, lam2, a, b, kap1, kap2, nu1, nu2))
        elif c == "nftsmc":
            d1, d2, h1, h2, ks, kw = g["d1"], g["d2"], g["h1"], g["h2"], g["ks"], g["kw"]
            out[c] = Law("nftsmc", lambda e, d1=d1, h1=h1: e + d1 * sig(e, h1),
                         lambda e, d1=d1, h1=h1: 1 + d1 * h1 * abs(e) ** (h1 - 1), d2, h2,
                         lambda s, ks=ks, kw=kw: -ks * s - kw * math.copysign(1.0, s) * (s != 0),
                         None, "none: reaching by -ks s - kw sign s takes a time that grows with s(0)",
                         (d1, d2, h1, h2, ks, kw))
        elif c in ("ftntsmc", "ntsmc"):
            beta, r, kw = g["beta"], g["p"] / g["q"], g["kw"]
            if c == "ftntsmc":
                kap1, kap2, nu1, nu2 = g["kap1"], g["kap2"], g["nu1"], g["nu2"]
                u_r = (lambda s, k1=kap1, k2=kap2, n1=nu1, n2=nu2, kw=kw:
                       -k1 * sig(s, n1) - k2 * sig(s, n2) - kw * math.copysign(1.0, s) * (s != 0))
            else:
                u_r = lambda s, kw=kw: -kw * math.copysign(1.0, s) * (s != 0)       # noqa: E731
            out[c] = Law(c, lambda e: e, lambda e: 1.0, 1 / beta, r, u_r,
                         None, "none: sliding on e1 + sig^(p/q)(e2)/beta takes a time that grows like |e1|^(1-q/p)",
                         tuple(g[k] for k in ("beta", "p", "q", "kw", "kap1", "kap2", "nu1", "nu2")))
    return out


def settling_time(law: Law, x: float, tol: float) -> float:
    """Settling time (last time |e1| > tol) of the ideal loop from e1(0) = x > 0, e2(0) = 0."""
    reached = lambda t, y: abs(law.s(*y)) - S_REL * abs(law.sigma(y[0])) - S_ABS      # noqa: E731
    reached.terminal, reached.direction = True, -1
    band = lambda t, y: abs(y[0]) - tol           # noqa: E731
    t_end = 10.0 + 10.0 * x                        # far beyond any reaching time of these laws
    sol = integrate.solve_ivp(law.rhs, (0.0, t_end), [x, 0.0], method="RK45", rtol=RTOL,
                              atol=[1e-12 * max(x, 1.0), 1e-12 * max(x, 1.0)], events=(reached, band))
    if sol.status != 1:
        raise ValueError(f"ideal loop of {law.name} from {x:g} rad: s did not reach 0 by {t_end:g} s (status {sol.status})")
    t_r = float(sol.t_events[0][0])
    e1_r = abs(float(sol.y_events[0][0][0]))
    if e1_r > tol:
        return t_r + law.slide_time(e1_r, tol)
    crossings = sol.t_events[1]
    return float(crossings[-1]) if len(crossings) else 0.0


def _round(v: float) -> float:
    return float(f"{v:.{ROUND}g}")


def sweep(values: dict, xs=X_GRID, tol: float = 1e-3) -> dict:
    """{controller: {"x": [...], "T": [...], "bound": float | None, "bound_text", "law"}} over the
    initial errors ``xs`` (one computation per distinct law; rounded, module docstring)."""
    out, done = {}, {}
    for c, law in laws(values).items():
        key = (law.name, law.gains)
        if key not in done:
            done[key] = [_round(settling_time(law, x, tol)) for x in xs]
        out[c] = {"x": list(xs), "T": done[key], "bound": None if law.bound is None else _round(law.bound),
                  "bound_text": law.bound_text, "law": law.name}
    return out
