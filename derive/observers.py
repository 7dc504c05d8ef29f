"""Disturbance observers of SPEC §2 and §6 as per-joint continuous-time templates.

An observer has a per-joint state, an estimate D_hat, and a state derivative that
depends on ``eta = q' - z1``, on the nominal acceleration ``f0`` and on ``q'``.
The controller step discretises it by one explicit Euler step (SPEC §5), then
applies ``lower_bounds`` (AFTDO keeps ``k3 >= k3_min``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from .conditions import Condition, positive
from .symbolic import sig

F0, DQ = sp.symbols("f0 dq", real=True)     # nominal acceleration f0(q, q', tau) and velocity, one joint


@dataclass(frozen=True)
class Observer:
    name: str
    params: tuple[sp.Symbol, ...]
    conditions: tuple[Condition, ...]
    state: tuple[sp.Symbol, ...]            # per-joint state symbols, in storage order
    D_hat: sp.Expr
    rate: tuple[sp.Expr, ...]               # d(state)/dt, same order
    init: tuple[sp.Expr, ...]               # state at t = 0 (SPEC §5: z1 = q', z2 = 0, u_eq = 0)
    lower_bounds: dict = field(default_factory=dict)   # state symbol -> lower bound after the step


def _ftdo_parts(k3, k2=None, k4=None, k5=None):
    """z1' and z2' of [17]; gains left as None drop their term (super-twisting)."""
    k1 = sp.Symbol("k1", positive=True)
    z1, z2 = sp.symbols("z1 z2", real=True)
    eta = DQ - z1
    dz1 = F0 + z2 + k1 * sig(eta, sp.Rational(1, 2))
    dz2 = k3 * sp.sign(eta)
    if k2 is not None:
        dz1 += k2 * sig(eta, sp.Rational(3, 2))
        dz2 += k4 * eta + k5 * sig(eta, 2)
    return k1, z1, z2, eta, dz1, dz2


def ftdo() -> Observer:
    """FTDO [17] with a fixed k3 (it must exceed the bound delta2 of |D'|)."""
    k2, k3, k4, k5 = sp.symbols("k2 k3 k4 k5", positive=True)
    k1, z1, z2, _, dz1, dz2 = _ftdo_parts(k3, k2, k4, k5)
    return Observer("ftdo", (k1, k2, k3, k4, k5), positive(k1, k2, k3, k4, k5), (z1, z2), z2, (dz1, dz2), (DQ, sp.S.Zero))


def aftdo() -> Observer:
    """AFTDO [28]-[29]: FTDO with a per-joint adaptive k3 driven by a filtered equivalent control."""
    k2, k4, k5 = sp.symbols("k2 k4 k5", positive=True)
    tau_f, beta_a, upsilon_a, rho0, rho1, rho2, c1, c2, k3_min = sp.symbols(
        "tau_f beta_a upsilon_a rho0 rho1 rho2 c1 c2 k3_min", positive=True)
    k3, uf = sp.symbols("k3 uf", real=True)     # adaptive gain, filtered equivalent control
    k3_init = sp.Symbol("k3", positive=True)    # the FTDO gain k3 is the adaptive gain's initial value
    k1, z1, z2, eta, dz1, dz2 = _ftdo_parts(k3, k2, k4, k5)
    duf = (k3 * sp.sign(eta) - uf) / tau_f
    delta = k3 - sp.Abs(uf) / beta_a - upsilon_a
    dk3 = -(rho0 + rho1 * sp.Abs(delta) ** c1 + rho2 * sp.Abs(delta) ** c2) * sp.sign(delta)
    params = (k1, k2, k3_init, k4, k5, tau_f, beta_a, upsilon_a, rho0, rho1, rho2, c1, c2, k3_min)
    conds = positive(k1, k2, k3_init, k4, k5, tau_f, upsilon_a, rho0, rho1, rho2, k3_min) + (
        Condition(beta_a, sp.S.Zero, sp.S.One), Condition(c1, sp.S.Zero, sp.S.One), Condition(c2, sp.S.One))
    return Observer("aftdo", params, conds, (z1, z2, k3, uf), z2, (dz1, dz2, dk3, duf),
                    (DQ, sp.S.Zero, k3_init, sp.S.Zero), {k3: k3_min})


def super_twisting() -> Observer:
    """Super-twisting observer: [17] with k2 = k4 = k5 = 0 (finite-time)."""
    k3 = sp.Symbol("k3", positive=True)
    k1, z1, z2, _, dz1, dz2 = _ftdo_parts(k3)
    return Observer("sto", (k1, k3), positive(k1, k3), (z1, z2), z2, (dz1, dz2), (DQ, sp.S.Zero))


def nonlinear_do() -> Observer:
    """Asymptotic NDO: ``D_hat = z + L q'``, ``z' = -L (f0 + D_hat)``."""
    L = sp.Symbol("L", positive=True)
    z = sp.Symbol("z", real=True)
    D_hat = z + L * DQ
    return Observer("ndo", (L,), positive(L), (z,), D_hat, (-L * (F0 + D_hat),), (-L * DQ,))


def no_observer() -> Observer:
    """No estimate: D_hat = 0 and no state."""
    return Observer("none", (), (), (), sp.S.Zero, (), ())
