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


def boundary_layer(law):
    """The law ``law()`` with sign(s) replaced by sat(s/phi) (a boundary layer of width phi):
    the *_bl variants of the sign-based laws."""
    def make() -> ReachingLaw:
        base, phi = law(), sp.Symbol("phi", positive=True)
        return ReachingLaw(f"{base.name}_bl", base.params + (phi,), base.conditions + positive(phi),
                           base.u_r.subs(sp.sign(S), _sat(phi)))
    return make
