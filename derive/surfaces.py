"""Sliding surfaces (SPEC §3, §6): s(e1, e2), its time derivative and the non-singular u_eq.

Each surface is one scalar expression per joint; s' and u_eq are obtained by
differentiation and by :func:`ftsmc.derive.symbolic.nonsingular`, never typed in.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .conditions import Condition, positive
from .symbolic import nonsingular, sig

E1, E2, DE2 = sp.symbols("e1 e2 de2", real=True)   # e1 = q - qd, e2 = q' - qd', de2 = e2'


@dataclass(frozen=True)
class Surface:
    """One joint's sliding variable and what the control law needs from it."""

    name: str
    params: tuple[sp.Symbol, ...]
    conditions: tuple[Condition, ...]
    s: sp.Expr          # s(e1, e2)
    ds: sp.Expr         # s' = ds/de1 e2 + ds/de2 e2'
    ds_de2: sp.Expr     # ds/de2, the gain of (u_r + D - D_hat) in s'
    u_eq: sp.Expr       # -(ds/de2)^-1 (ds/de1) e2, with no negative power of |e2|


def _surface(name: str, s: sp.Expr, params: tuple, conditions: tuple) -> Surface:
    ds_de1, ds_de2 = sp.diff(s, E1), sp.diff(s, E2)
    ds = ds_de1 * E2 + ds_de2 * DE2
    raw = -ds_de1 * E2 / ds_de2
    intervals = {c.expr: c.interval() for c in conditions}
    return Surface(name, params, conditions, s, ds, ds_de2, nonsingular(raw, E2, intervals))


def arctan_nftsm() -> Surface:
    """[40]: ``s = arctan(e1) + lam1 sig^a(e1) + lam2 sig^b(e2)``, 1 < b < 2, a > b."""
    lam1, lam2, a, b = sp.symbols("lam1 lam2 a b", positive=True)
    conds = positive(lam1, lam2) + (Condition(b, sp.S.One, sp.Integer(2)), Condition(a - b, sp.S.Zero))
    return _surface("arctan_nftsm", sp.atan(E1) + lam1 * sig(E1, a) + lam2 * sig(E2, b),
                    (lam1, lam2, a, b), conds)


def linear_nftsm() -> Surface:
    """nftsmc: ``s = e1 + d1 sig^h1(e1) + d2 sig^h2(e2)``, 1 < h2 < 2, h1 > h2."""
    d1, d2, h1, h2 = sp.symbols("d1 d2 h1 h2", positive=True)
    conds = positive(d1, d2) + (Condition(h2, sp.S.One, sp.Integer(2)), Condition(h1 - h2, sp.S.Zero))
    return _surface("linear_nftsm", E1 + d1 * sig(E1, h1) + d2 * sig(E2, h2), (d1, d2, h1, h2), conds)


def ntsm() -> Surface:
    """ftntsmc, ntsmc: ``s = e1 + (1/beta) sig^(p/q)(e2)``, 1 < p/q < 2."""
    beta, p, q = sp.symbols("beta p q", positive=True)
    conds = positive(beta, p, q) + (Condition(p / q, sp.S.One, sp.Integer(2)),)
    return _surface("ntsm", E1 + sig(E2, p / q) / beta, (beta, p, q), conds)
