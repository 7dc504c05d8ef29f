"""Reaching / switching laws u_r(s) of SPEC §3 and §6, one scalar expression per joint."""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .conditions import Condition, positive
from .symbolic import sig

S = sp.Symbol("s", real=True)


@dataclass(frozen=True)
class ReachingLaw:
    name: str
    params: tuple[sp.Symbol, ...]
    conditions: tuple[Condition, ...]
    u_r: sp.Expr        # u_r(s)


def _power_terms():
    kap1, kap2, nu1, nu2 = sp.symbols("kap1 kap2 nu1 nu2", positive=True)
    conds = positive(kap1, kap2) + (Condition(nu1, sp.S.Zero, sp.S.One), Condition(nu2, sp.S.One))
    return (kap1, kap2, nu1, nu2), conds, -kap1 * sig(S, nu1) - kap2 * sig(S, nu2)


def fixed_time_power() -> ReachingLaw:
    """[43]-[45]: ``u_r = -kap1 sig^nu1(s) - kap2 sig^nu2(s)``, 0 < nu1 < 1 < nu2 (continuous)."""
    params, conds, u = _power_terms()
    return ReachingLaw("fixed_time_power", params, conds, u)


def power_plus_switch() -> ReachingLaw:
    """ftntsmc: ``-kap1 sig^nu1(s) - kap2 sig^nu2(s) - kw sign(s)``."""
    params, conds, u = _power_terms()
    kw = sp.Symbol("kw", positive=True)
    return ReachingLaw("power_plus_switch", params + (kw,), conds + positive(kw), u - kw * sp.sign(S))


def linear_plus_switch() -> ReachingLaw:
    """nftsmc: ``-ks s - kw sign(s)``."""
    ks, kw = sp.symbols("ks kw", positive=True)
    return ReachingLaw("linear_plus_switch", (ks, kw), positive(ks, kw), -ks * S - kw * sp.sign(S))


def switch() -> ReachingLaw:
    """ntsmc: ``-kw sign(s)``."""
    kw = sp.Symbol("kw", positive=True)
    return ReachingLaw("switch", (kw,), positive(kw), -kw * sp.sign(S))


def _sat(phi: sp.Symbol) -> sp.Expr:
    """sat(s/phi) = min(max(s/phi, -1), 1): the boundary-layer replacement of sign(s)."""
    return sp.Min(sp.Max(S / phi, -1), 1)


def linear_plus_sat() -> ReachingLaw:
    """nftsmc_bl: ``-ks s - kw sat(s/phi)`` (boundary layer of width phi)."""
    ks, kw, phi = sp.symbols("ks kw phi", positive=True)
    return ReachingLaw("linear_plus_sat", (ks, kw, phi), positive(ks, kw, phi), -ks * S - kw * _sat(phi))


def power_plus_sat() -> ReachingLaw:
    """ftntsmc_bl: ``-kap1 sig^nu1(s) - kap2 sig^nu2(s) - kw sat(s/phi)``."""
    params, conds, u = _power_terms()
    kw, phi = sp.symbols("kw phi", positive=True)
    return ReachingLaw("power_plus_sat", params + (kw, phi), conds + positive(kw, phi), u - kw * _sat(phi))


def sat_switch() -> ReachingLaw:
    """ntsmc_bl: ``-kw sat(s/phi)``."""
    kw, phi = sp.symbols("kw phi", positive=True)
    return ReachingLaw("sat_switch", (kw, phi), positive(kw, phi), -kw * _sat(phi))
