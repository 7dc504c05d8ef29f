"""Settling-time bounds of SPEC §4: Lemmas 1-3, the least bound T*, the reaching and sliding stages, their total.

Two layers, kept side by side so each can check the other:

- symbolic: ``*_expressions()`` return frozen :class:`Expressions` (an ordered symbol list and named
  SymPy expressions), the form shown by ``settling-time --latex``;
- numeric: :func:`lemma1`, :func:`lemma2`, :func:`reaching_bound`, :func:`sliding_bound`,
  :func:`design` and :func:`propose_scaling` return frozen dataclasses of floats.

Every precondition is validated; a violation raises :class:`BoundError` whose message names the
parameter and the condition, e.g. ``p*gamma must be < 1 (got 1.2)``.

Conventions fixed here (SPEC §4 leaves them open):

- The *least* bound of Lemma 2 is the exact worst-case time of its comparison system
  ``V' = -(alpha V^p + beta V^k)^gamma + theta`` (theta constant, the worst case of the inequality)
  to reach the residual set of the lemma, ``int_{V_r}^inf dV / ((alpha V^p + beta V^k)^gamma - theta)``.
  It tends to T* as theta -> 0 and never exceeds T*/mu <= T2.
- ``rho_min`` (lower bound of ``lam2 b |e2_i|^(b-1)`` on the reaching region) is the user's
  assumption; its default :data:`DEFAULT_RHO_MIN` = 1 is a normalisation, not a property of the
  plant: with gamma = 1 both reaching bounds are exactly proportional to ``1/rho_min``.
- Design inverse: the reaching gains are scaled as ``(kap1, kap2) -> c (kap1, kap2)``; the surface
  is scaled as ``lam1 -> c lam1`` only (see :func:`propose_scaling` for why not lam2).
"""
from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import sympy as sp
from scipy import integrate, optimize, special

DEFAULT_RHO_MIN = 1.0
"""Default lower bound of ``lam2 b |e2|^(b-1)`` on the reaching region (an assumption; see module doc)."""

_QUAD = dict(epsabs=0.0, epsrel=1e-12, limit=200)
_QUAD_ACCEPT = 1e-9      # relative error estimate accepted when QUADPACK warns at its 1e-12 target


class BoundError(ValueError):
    """A parameter violates a precondition of a settling-time bound (the message names both)."""


# --------------------------------------------------------------------------- validation


def _number(name: str, x: Any) -> float:
    """``x`` as a finite float, or BoundError naming ``name``."""
    if isinstance(x, bool):
        raise BoundError(f"{name} must be a number (got {x!r})")
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise BoundError(f"{name} must be a number (got {x!r})") from None
    if not math.isfinite(v):
        raise BoundError(f"{name} must be finite (got {v})")
    return v


def _positive(name: str, x: Any) -> float:
    v = _number(name, x)
    if not v > 0:
        raise BoundError(f"{name} must be > 0 (got {v:g})")
    return v


def _between(name: str, x: Any, low: float, high: float) -> float:
    v = _number(name, x)
    if not low < v < high:
        raise BoundError(f"{name} must satisfy {low:g} < {name} < {high:g} (got {v:g})")
    return v


def _check_lemma1(alpha, beta, p, k, gamma) -> tuple[float, float, float, float, float]:
    alpha, beta = _positive("alpha", alpha), _positive("beta", beta)
    p, k, gamma = _positive("p", p), _positive("k", k), _positive("gamma", gamma)
    if not p * gamma < 1:
        raise BoundError(f"p*gamma must be < 1 (got {p * gamma:g})")
    if not k * gamma > 1:
        raise BoundError(f"k*gamma must be > 1 (got {k * gamma:g})")
    return alpha, beta, p, k, gamma


def _check_theta_mu(theta, mu) -> tuple[float, float]:
    return _positive("theta", theta), _between("mu", mu, 0.0, 1.0)


def _check_surface(lam1, lam2, a, b) -> tuple[float, float, float, float]:
    lam1, lam2 = _positive("lam1", lam1), _positive("lam2", lam2)
    b = _between("b", b, 1.0, 2.0)
    a = _number("a", a)
    if not a > b:
        raise BoundError(f"a must be > b (got a={a:g}, b={b:g})")
    return lam1, lam2, a, b


def _check_reaching(kap1, kap2, nu1, nu2, n, rho_min) -> tuple[float, float, float, float, int, float]:
    kap1, kap2 = _positive("kap1", kap1), _positive("kap2", kap2)
    nu1 = _between("nu1", nu1, 0.0, 1.0)
    nu2 = _number("nu2", nu2)
    if not nu2 > 1:
        raise BoundError(f"nu2 must be > 1 (got {nu2:g})")
    nv = _number("n", n)
    if nv < 1 or nv != int(nv):
        raise BoundError(f"n (number of joints) must be a positive integer (got {n!r})")
    return kap1, kap2, nu1, nu2, int(nv), _positive("rho_min", rho_min)


def _check_observer(observer) -> float | None:
    if observer is None:
        return None
    v = _number("observer bound", observer)
    if v < 0:
        raise BoundError(f"observer bound must be >= 0 (got {v:g})")
    return v


# --------------------------------------------------------------------------- symbolic layer


@dataclass(frozen=True)
class Expressions:
    """Named SymPy expressions over an explicit, ordered symbol list (order never from SymPy)."""

    title: str
    symbols: tuple[sp.Symbol, ...]
    items: tuple[tuple[str, sp.Expr], ...]

    def __getitem__(self, name: str) -> sp.Expr:
        for key, expr in self.items:
            if key == name:
                return expr
        raise KeyError(name)

    def names(self) -> tuple[str, ...]:
        return tuple(key for key, _ in self.items)


_LATEX_NAMES = {
    "lam1": r"\lambda_1", "lam2": r"\lambda_2", "kap1": r"\kappa_1", "kap2": r"\kappa_2",
    "rho_min": r"\rho_{\min}", "T_obs": r"T_{\mathrm{obs}}", "T_reach": r"T_{\mathrm{reach}}",
    "T_slide": r"T_{\mathrm{slide}}",
}
_LATEX_LHS = {
    "T1": "T_1", "T_least": "T^*", "T2": "T_2", "T2_least": r"T_2^*", "integral": "T^*",
    "residual_V": r"V_{\mathrm{res}}", "m_p": "m_p", "m_k": "m_k", "z1": "z_1", "z2": "z_2",
    "alpha": r"\alpha", "beta": r"\beta", "p": "p", "k": "k", "gamma": r"\gamma",
    "T_reach_classical": r"T_{\mathrm{reach}}", "T_reach_least": r"T_{\mathrm{reach}}^*",
    "Ts_exact": r"T_s^*", "Ts_closed": r"T_s", "T_total": "T",
}


def latex(exprs: Expressions) -> str:
    """One ``lhs = rhs`` LaTeX line per expression (SPEC symbol names rendered as Greek letters)."""
    names = {s: _LATEX_NAMES[s.name] for s in _all_symbols(exprs) if s.name in _LATEX_NAMES}
    return "\n".join(f"{_LATEX_LHS.get(key, key)} = {sp.latex(expr, symbol_names=names)}"
                     for key, expr in exprs.items)


def lambdify(exprs: Expressions, name: str) -> Callable[..., float]:
    """Numeric function of ``exprs.symbols`` (in that order) for the expression ``name``.

    The symbols are swapped for dummies first: the Lemma parameter is called ``gamma``, which
    would otherwise shadow the Gamma function in the generated code.
    """
    dummies = [sp.Dummy(s.name) for s in exprs.symbols]
    expr = exprs[name].xreplace(dict(zip(exprs.symbols, dummies)))
    return sp.lambdify(dummies, expr, ["scipy", "math"])


def _all_symbols(exprs: Expressions) -> set[sp.Symbol]:
    out = set(exprs.symbols)
    for _, expr in exprs.items:
        out |= {s for s in expr.free_symbols if isinstance(s, sp.Symbol)}
    return out


def _lemma_symbols():
    return sp.symbols("alpha beta p k gamma", positive=True)


def lemma1_expressions() -> Expressions:
    """Lemma 1 bound T1, the least bound T* (Gamma form) and the integral it equals."""
    alpha, beta, p, k, gamma = _lemma_symbols()
    V = sp.Symbol("V", positive=True)
    m_p = (1 - p * gamma) / (k - p)
    m_k = (k * gamma - 1) / (k - p)
    T1 = 1 / (alpha**gamma * (1 - p * gamma)) + 1 / (beta**gamma * (k * gamma - 1))
    T_least = (sp.gamma(m_p) * sp.gamma(m_k) / (alpha**gamma * sp.gamma(gamma) * (k - p))
               * (alpha / beta) ** m_p)
    integral = sp.Integral(1 / (alpha * V**p + beta * V**k) ** gamma, (V, 0, sp.oo))
    return Expressions(
        "Lemma 1: V' <= -(alpha V^p + beta V^k)^gamma",
        (alpha, beta, p, k, gamma),
        (("T1", T1), ("m_p", m_p), ("m_k", m_k), ("T_least", T_least), ("integral", integral)),
    )


def lemma2_expressions() -> Expressions:
    """Lemma 2 bound T2, its residual set and the least time to reach that set (an integral)."""
    alpha, beta, p, k, gamma = _lemma_symbols()
    theta, mu = sp.symbols("theta mu", positive=True)
    V = sp.Symbol("V", positive=True)
    T2 = (1 / (mu * alpha**gamma * (1 - p * gamma)) + 1 / (mu * beta**gamma * (k * gamma - 1)))
    level = theta / (1 - mu)
    residual = sp.Min(alpha ** (-1 / p) * level ** (1 / (gamma * p)),
                      beta ** (-1 / k) * level ** (1 / (gamma * k)))
    V_r = sp.Symbol("V_res", positive=True)
    least = sp.Integral(1 / ((alpha * V**p + beta * V**k) ** gamma - theta), (V, V_r, sp.oo))
    return Expressions(
        "Lemma 2: V' <= -(alpha V^p + beta V^k)^gamma + theta",
        (alpha, beta, p, k, gamma, theta, mu),
        (("T2", T2), ("residual_V", residual), ("T2_least", least)),
    )


def _gain_symbols():
    return sp.symbols("kap1 kap2 nu1 nu2 n rho_min", positive=True)


def reaching_expressions() -> Expressions:
    """Lemma 3 mapping of (kap1, kap2, nu1, nu2, n, rho_min) onto Lemma 1 (gamma = 1) and its bounds."""
    kap1, kap2, nu1, nu2, n, rho_min = _gain_symbols()
    z1 = (1 + nu1) / 2
    z2 = (1 + nu2) / 2
    alpha = rho_min * kap1 * 2**z1
    beta = rho_min * kap2 * n ** (1 - z2) * 2**z2
    l1 = lemma1_expressions()
    a_, b_, p_, k_, g_ = l1.symbols
    sub = {a_: alpha, b_: beta, p_: z1, k_: z2, g_: sp.S.One}
    return Expressions(
        "Reaching (V = s's/2): V' <= -rho_min (kap1 2^z1 V^z1 + kap2 n^(1-z2) 2^z2 V^z2)",
        (kap1, kap2, nu1, nu2, n, rho_min),
        (("z1", z1), ("z2", z2), ("alpha", alpha), ("beta", beta), ("p", z1), ("k", z2),
         ("gamma", sp.S.One),
         ("T_reach_classical", l1["T1"].subs(sub)), ("T_reach_least", l1["T_least"].subs(sub))),
    )


def sliding_expressions() -> Expressions:
    """Per-joint sliding phase on s = 0: the exact worst case Ts* (an integral) and its closed form."""
    lam1, lam2, a, b = sp.symbols("lam1 lam2 a b", positive=True)
    x = sp.Symbol("x", positive=True)
    r = 1 / b
    exact = sp.Integral(lam2**r / (sp.atan(x) + lam1 * x**a) ** r, (x, 0, sp.oo))
    closed = 2 ** (1 - r) * lam2**r * (1 / ((sp.pi / 4) ** r * (1 - r)) + 1 / (lam1**r * (a / b - 1)))
    return Expressions(
        "Sliding (s = 0): d|e1|/dt = -lam2^(-1/b) (|arctan e1| + lam1 |e1|^a)^(1/b)",
        (lam1, lam2, a, b),
        (("Ts_exact", exact), ("Ts_closed", closed)),
    )


def total_expression() -> Expressions:
    """Theorem 3: the settling time is at most the sum of the three stage bounds."""
    T_obs, T_reach, T_slide = sp.symbols("T_obs T_reach T_slide", nonnegative=True)
    return Expressions("Theorem 3: total", (T_obs, T_reach, T_slide),
                       (("T_total", T_obs + T_reach + T_slide),))


# --------------------------------------------------------------------------- Lemmas 1 and 2


@dataclass(frozen=True)
class Lemma1Bound:
    """Lemma 1 for ``V' <= -(alpha V^p + beta V^k)^gamma``: classical T1 and least T* (s)."""

    alpha: float
    beta: float
    p: float
    k: float
    gamma: float
    T_classical: float
    T_least: float


@dataclass(frozen=True)
class Lemma2Bound:
    """Lemma 2 for ``V' <= -(alpha V^p + beta V^k)^gamma + theta``: T2, least time, residual set."""

    alpha: float
    beta: float
    p: float
    k: float
    gamma: float
    theta: float
    mu: float
    T_classical: float
    T_least: float
    residual_V: float


def _quad(f, lo, hi, **kw) -> float:
    """scipy quad at relative 1e-12; a warning is tolerated only if the error estimate is < 1e-9."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", integrate.IntegrationWarning)
        value, err = integrate.quad(f, lo, hi, **_QUAD, **kw)
    if caught and not err <= _QUAD_ACCEPT * abs(value):
        raise BoundError(f"quadrature did not converge (estimate {value:.6g} +- {err:.2g}); "
                         "parameters too extreme")
    return value


def _exp(log_value: float, what: str) -> float:
    """``exp(log_value)``, or BoundError when the result is not a finite, nonzero double."""
    if not log_value < 709.0:
        raise BoundError(f"{what} overflows a double (log = {log_value:.6g}); parameters too extreme")
    if not log_value > -708.0:
        raise BoundError(f"{what} underflows a double (log = {log_value:.6g}); parameters too extreme")
    return math.exp(log_value)


def _log_rate(u: float, la: float, lb: float, p: float, k: float, gamma: float) -> float:
    """log of (alpha V^p + beta V^k)^gamma at V = e^u, from la = log alpha, lb = log beta."""
    x, y = la + p * u, lb + k * u
    m = max(x, y)
    return gamma * (m + math.log1p(math.exp(-abs(x - y))))


def classical_time(alpha, beta, p, k, gamma) -> float:
    """T1 of Lemma 1, the paper's bound."""
    alpha, beta, p, k, gamma = _check_lemma1(alpha, beta, p, k, gamma)
    t_p = math.exp(-gamma * math.log(alpha)) / (1 - p * gamma) if -gamma * math.log(alpha) < 700 else math.inf
    t_k = math.exp(-gamma * math.log(beta)) / (k * gamma - 1) if -gamma * math.log(beta) < 700 else math.inf
    if not math.isfinite(t_p + t_k):
        raise BoundError("T1 overflows a double; parameters too extreme")
    return t_p + t_k


def least_time(alpha, beta, p, k, gamma) -> float:
    """T*, the smallest uniform bound for Lemma 1 (Aldana-López et al. 2019), in Gamma form.

    Equals ``int_0^inf dV / (alpha V^p + beta V^k)^gamma``; evaluated through log-Gamma so that
    extreme parameters neither overflow nor lose digits.
    """
    alpha, beta, p, k, gamma = _check_lemma1(alpha, beta, p, k, gamma)
    m_p = (1 - p * gamma) / (k - p)
    m_k = (k * gamma - 1) / (k - p)
    log_t = (special.gammaln(m_p) + special.gammaln(m_k) - special.gammaln(gamma)
             - gamma * math.log(alpha) - math.log(k - p) + m_p * (math.log(alpha) - math.log(beta)))
    return _exp(float(log_t), "T*")


def lemma1(alpha, beta, p, k, gamma) -> Lemma1Bound:
    """Both Lemma 1 bounds, validated."""
    alpha, beta, p, k, gamma = _check_lemma1(alpha, beta, p, k, gamma)
    return Lemma1Bound(alpha, beta, p, k, gamma,
                       classical_time(alpha, beta, p, k, gamma), least_time(alpha, beta, p, k, gamma))


def _log_residual(alpha, beta, p, k, gamma, theta, mu) -> float:
    log_level = math.log(theta) - math.log1p(-mu)
    return min((log_level / gamma - math.log(alpha)) / p, (log_level / gamma - math.log(beta)) / k)


def residual_set(alpha, beta, p, k, gamma, theta, mu) -> float:
    """V_res of Lemma 2: outside ``{V <= V_res}``, ``V' <= -mu (alpha V^p + beta V^k)^gamma``.

    ``V_res = min(alpha^(-1/p) (theta/(1-mu))^(1/(gamma p)), beta^(-1/k) (theta/(1-mu))^(1/(gamma k)))``.
    """
    alpha, beta, p, k, gamma = _check_lemma1(alpha, beta, p, k, gamma)
    theta, mu = _check_theta_mu(theta, mu)
    return _exp(_log_residual(alpha, beta, p, k, gamma, theta, mu), "residual set V_res")


def _lemma2_least(alpha, beta, p, k, gamma, theta, log_v_r) -> float:
    """``int_{V_r}^inf dV / ((alpha V^p + beta V^k)^gamma - theta)``, by quadrature in u = ln V.

    In u the integrand ``exp(u - L) / (1 - theta exp(-L))``, L = log of the rate, is smooth and
    decays exponentially (rate k gamma - 1); on [ln V_r, inf) theta exp(-L) <= 1 - mu < 1.
    Breakpoints at the crossover of the two powers and a few of its widths.
    """
    la, lb = math.log(alpha), math.log(beta)

    def f(u):
        lr = _log_rate(u, la, lb, p, k, gamma)
        return math.exp(u - lr) / (1.0 - theta * math.exp(-lr))

    u_c = (la - lb) / (k - p)                   # the two powers are equal here
    width = 1.0 / (k - p)                       # the crossover spans a few of these in u
    cuts = sorted({u for u in (u_c - 4 * width, u_c, u_c + 4 * width) if u > log_v_r})
    edges = [log_v_r, *cuts, math.inf]
    total = sum(_quad(f, lo, hi) for lo, hi in zip(edges, edges[1:]))
    if not math.isfinite(total):
        raise BoundError("Lemma 2 least time is not representable; parameters too extreme")
    return total


def lemma2(alpha, beta, p, k, gamma, theta, mu) -> Lemma2Bound:
    """Lemma 2: classical T2 = T1/mu, the least time to the residual set, and that set."""
    alpha, beta, p, k, gamma = _check_lemma1(alpha, beta, p, k, gamma)
    theta, mu = _check_theta_mu(theta, mu)
    log_v_r = _log_residual(alpha, beta, p, k, gamma, theta, mu)
    return Lemma2Bound(alpha, beta, p, k, gamma, theta, mu,
                       classical_time(alpha, beta, p, k, gamma) / mu,
                       _lemma2_least(alpha, beta, p, k, gamma, theta, log_v_r),
                       _exp(log_v_r, "residual set V_res"))


# --------------------------------------------------------------------------- reaching stage


@dataclass(frozen=True)
class ReachingParams:
    """Lemma 1 parameters (gamma = 1) of the reaching phase, from the gains through Lemma 3."""

    kap1: float
    kap2: float
    nu1: float
    nu2: float
    n: int
    rho_min: float
    alpha: float
    beta: float
    p: float
    k: float
    gamma: float = 1.0


def reaching_params(kap1, kap2, nu1, nu2, n, rho_min=DEFAULT_RHO_MIN) -> ReachingParams:
    """``alpha = rho_min kap1 2^z1``, ``beta = rho_min kap2 n^(1-z2) 2^z2``, ``p = z1``, ``k = z2``."""
    kap1, kap2, nu1, nu2, n, rho_min = _check_reaching(kap1, kap2, nu1, nu2, n, rho_min)
    z1, z2 = (1 + nu1) / 2, (1 + nu2) / 2
    return ReachingParams(kap1, kap2, nu1, nu2, n, rho_min,
                          alpha=rho_min * kap1 * 2**z1, beta=rho_min * kap2 * n ** (1 - z2) * 2**z2,
                          p=z1, k=z2)


def reaching_bound(kap1, kap2, nu1, nu2, n, rho_min=DEFAULT_RHO_MIN, theta=None, mu=None):
    """Reaching-phase bound: Lemma 1 (D_hat = D), or Lemma 2 when an observer residual theta is given.

    Returns ``(ReachingParams, Lemma1Bound | Lemma2Bound)``.
    """
    rp = reaching_params(kap1, kap2, nu1, nu2, n, rho_min)
    if theta is None:
        if mu is not None:
            raise BoundError("mu is only used with theta (Lemma 2); give both or neither")
        return rp, lemma1(rp.alpha, rp.beta, rp.p, rp.k, rp.gamma)
    if mu is None:
        raise BoundError("theta needs mu (0 < mu < 1) for Lemma 2")
    return rp, lemma2(rp.alpha, rp.beta, rp.p, rp.k, rp.gamma, theta, mu)


# --------------------------------------------------------------------------- sliding stage


@dataclass(frozen=True)
class SlidingBound:
    """Sliding phase per joint: exact worst case Ts* and the closed-form bound (s)."""

    lam1: float
    lam2: float
    a: float
    b: float
    Ts_exact: float
    Ts_closed: float


def sliding_closed_form(lam1, lam2, a, b) -> float:
    """``2^(1-1/b) lam2^(1/b) [1/((pi/4)^(1/b)(1-1/b)) + 1/(lam1^(1/b)(a/b-1))]`` (SPEC §4)."""
    lam1, lam2, a, b = _check_surface(lam1, lam2, a, b)
    r = 1 / b
    return 2 ** (1 - r) * lam2**r * (1 / ((math.pi / 4) ** r * (1 - r)) + 1 / (lam1**r * (a * r - 1)))


def sliding_exact(lam1, lam2, a, b) -> float:
    """Ts* = ``int_0^inf lam2^(1/b) dx / (arctan x + lam1 x^a)^(1/b)``, the worst case over all e1(0).

    Quadrature in three pieces so that no piece is singular or spans many decades in x:
    ``[0, lo]`` with the weight ``x^(-1/b)``; ``[lo, hi]`` in ``u = ln x``; ``[hi, inf)`` through
    ``x = hi/t`` with the weight ``t^(a/b - 2)``. lo and hi bracket the crossovers of the terms.
    """
    lam1, lam2, a, b = _check_surface(lam1, lam2, a, b)
    r = 1 / b
    cross = (1.0, lam1 ** (-1 / (a - 1)), (math.pi / (2 * lam1)) ** (1 / a))
    lo, hi = min(cross), max(cross)

    def head(x):                       # (x / (atan x + lam1 x^a))^r, -> 1 as x -> 0
        return 1.0 if x == 0.0 else (x / (math.atan(x) + lam1 * x**a)) ** r

    def mid(u):
        x = math.exp(u)
        return x / (math.atan(x) + lam1 * x**a) ** r

    def tail(t):                       # hi (t^a atan(hi/t) + lam1 hi^a)^(-r)
        s = 0.0 if t == 0.0 else t**a * math.atan(hi / t)
        return hi / (s + lam1 * hi**a) ** r

    total = _quad(head, 0.0, lo, weight="alg", wvar=(-r, 0.0))
    if hi > lo:
        total += _quad(mid, math.log(lo), math.log(hi))
    total += _quad(tail, 0.0, 1.0, weight="alg", wvar=(a * r - 2.0, 0.0))
    value = lam2**r * total
    if not (math.isfinite(value) and value > 0):
        raise BoundError("Ts* is not representable; parameters too extreme")
    return value


def sliding_bound(lam1, lam2, a, b) -> SlidingBound:
    """Both sliding-phase numbers, validated."""
    lam1, lam2, a, b = _check_surface(lam1, lam2, a, b)
    return SlidingBound(lam1, lam2, a, b, sliding_exact(lam1, lam2, a, b),
                        sliding_closed_form(lam1, lam2, a, b))


# --------------------------------------------------------------------------- scenario


def load_scenario(path: str | Path | None = None, overrides=(), robot=None):
    """``robot``'s scenario (default the paper's, SPEC §5) with a TOML file and ``key=value``
    overrides (ftsmc.runtime.scenario): a typed Scenario."""
    from ftsmc.runtime import scenario
    return scenario.load(path, list(overrides), robot=robot)


BOUND_GAINS = ("lam1", "lam2", "a", "b", "kap1", "kap2", "nu1", "nu2")


def scenario_gains(scenario) -> tuple[dict[str, float], int]:
    """The gains the bounds use (the proposed law's) and n, the robot's number of joints."""
    gains = scenario.controller_values("proposed")
    out = {}
    for name in BOUND_GAINS:
        if name not in gains:
            raise BoundError(f"scenario: gains.{name} missing")
        out[name] = _number(f"gains.{name}", gains[name])
    return out, scenario.n


# --------------------------------------------------------------------------- design


@dataclass(frozen=True)
class DesignBounds:
    """Stage bounds and their total (Theorem 3) for one set of gains (s).

    ``observer`` is the user's bound or None (not defined: then the totals exclude it).
    """

    reaching: ReachingParams
    reach: Lemma1Bound | Lemma2Bound
    slide: SlidingBound
    observer: float | None
    total_classical: float
    total_least: float

    @property
    def observer_included(self) -> bool:
        return self.observer is not None


def design(gains: Mapping[str, float], n: int, rho_min=DEFAULT_RHO_MIN, observer=None,
           theta=None, mu=None) -> DesignBounds:
    """Reach (Lemma 1, or 2 with theta), slide (Ts*, closed form), observer (user's) and total."""
    missing = [g for g in BOUND_GAINS if g not in gains]
    if missing:
        raise BoundError(f"gains missing: {', '.join(missing)}")
    observer = _check_observer(observer)
    rp, reach = reaching_bound(gains["kap1"], gains["kap2"], gains["nu1"], gains["nu2"], n,
                               rho_min, theta, mu)
    slide = sliding_bound(gains["lam1"], gains["lam2"], gains["a"], gains["b"])
    obs = observer or 0.0
    return DesignBounds(rp, reach, slide, observer,
                        obs + reach.T_classical + slide.Ts_closed,
                        obs + reach.T_least + slide.Ts_exact)


@dataclass(frozen=True)
class ScalingProposal:
    """Smallest factor c on one gain group that brings the least total bound down to the target.

    ``factor`` is None when the target cannot be reached by this group (``message`` says why).
    At ``factor`` the least total equals the target; any larger factor gives less.
    """

    group: str                          # "reaching" or "surface"
    scaled: tuple[str, ...]             # gain names multiplied by the factor
    target: float
    factor: float | None
    before: dict[str, float]
    after: dict[str, float] | None
    total_least_before: float
    total_least_after: float | None
    already_met: bool
    message: str


def _smallest_factor(total: Callable[[float], float], target: float,
                     c_min: float = 1e-12, c_max: float = 1e12) -> float | None:
    """Root of ``total(c) = target`` for a total decreasing in c, bracketed by doubling from c = 1."""
    f = lambda c: total(c) - target   # noqa: E731
    c = 1.0
    if f(c) >= 0:
        while f(c) >= 0:
            if c >= c_max:
                return None
            c *= 2.0
        lo, hi = c / 2.0, c
    else:
        while f(c) < 0:
            if c <= c_min:
                return c
            c /= 2.0
        lo, hi = c, 2.0 * c
    return optimize.brentq(f, lo, hi, xtol=1e-14, rtol=1e-12)


def propose_scaling(gains: Mapping[str, float], n: int, target_T, rho_min=DEFAULT_RHO_MIN,
                    observer=None, theta=None, mu=None) -> tuple[ScalingProposal, ScalingProposal]:
    """Design inverse: the factor on (kap1, kap2), and separately on the surface, meeting target_T.

    The least total ``T_obs + T_reach* + Ts*`` is decreasing in each factor:

    - reaching: ``(kap1, kap2) -> c (kap1, kap2)`` scales alpha and beta by c, so (gamma = 1) the
      Lemma 1 bounds scale exactly as 1/c;
    - surface: ``lam1 -> c lam1``. The integrand of Ts* falls pointwise as lam1 grows, and Ts* -> 0
      as c -> inf (slowly, about c^(-(1-1/b)/(a-1))). lam2 is not scaled: ``rho = lam2 b |e2|^(b-1)``
      is what rho_min bounds, so making the sliding faster through lam2 -> lam2/c (Ts* ~ c^(-1/b))
      would shrink rho_min by 1/c and lengthen the reaching bound by c, coupling the two stages.

    When the other stages alone already reach the target, the group cannot help; the proposal then
    has ``factor = None``. When the target is already met, ``factor < 1`` says how far the group
    could be relaxed.
    """
    target = _positive("target T", target_T)
    now = design(gains, n, rho_min, observer, theta, mu)
    obs = now.observer or 0.0
    out = []
    for group, names in (("reaching", ("kap1", "kap2")), ("surface", ("lam1",))):
        if group == "reaching":
            rest, what = obs + now.slide.Ts_exact, "slide + observer"
        else:
            rest, what = obs + now.reach.T_least, "reach + observer"
        before = {g: float(gains[g]) for g in BOUND_GAINS}

        def scaled(c, names=names):
            return {**before, **{g: before[g] * c for g in names}}

        def total(c, scaled=scaled):
            return design(scaled(c), n, rho_min, observer, theta, mu).total_least

        already = now.total_least < target
        label = ", ".join(names)
        if rest >= target:
            out.append(ScalingProposal(
                group, names, target, None, before, None, now.total_least, None, already,
                f"cannot reach T = {target:g} s by scaling {label}: {what} alone is {rest:.6g} s"))
            continue
        c = _smallest_factor(total, target)
        if c is None:
            out.append(ScalingProposal(
                group, names, target, None, before, None, now.total_least, None, already,
                f"cannot reach T = {target:g} s by scaling {label} up to a factor 1e12"))
            continue
        after = scaled(c)
        changes = ", ".join(f"{g} {before[g]:g} -> {after[g]:.6g}" for g in names)
        if already:
            msg = (f"already met (least total {now.total_least:.6g} s < {target:g} s); "
                   f"{label} could be scaled down to c = {c:.6g} ({changes})")
        else:
            msg = f"scale {label} by c = {c:.6g}: {changes}"
        out.append(ScalingProposal(group, names, target, c, before, after, now.total_least,
                                   total(c), already, msg))
    return out[0], out[1]
