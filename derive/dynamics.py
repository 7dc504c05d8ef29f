"""Lagrangian dynamics of the planar n-link arm (SPEC §1): N, B (Christoffel), G, friction.

Everything is derived from the kinetic and potential energy; nothing is typed in.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.simplify.fu import TR8


class ModelError(ValueError):
    """An invalid robot description (names the parameter and the violated condition)."""


@dataclass(frozen=True)
class ArmModel:
    """Symbolic dynamics ``N(q) q'' + B(q, q') q' + G(q) = tau`` of one arm.

    ``params`` is the ordered list of physical parameter symbols (SPEC §7 names);
    ``friction_params`` those of ``F(q') = Fc tanh(q'/vs) + Fv q'``.
    """

    name: str
    n: int
    point_mass: bool
    q: tuple[sp.Symbol, ...]
    dq: tuple[sp.Symbol, ...]
    params: tuple[sp.Symbol, ...]
    T: sp.Expr
    V: sp.Expr
    N: sp.Matrix
    B: sp.Matrix
    G: sp.Matrix
    friction_params: tuple[sp.Symbol, ...]
    F: sp.Matrix


def _vec(prefix: str, n: int, **assumptions) -> tuple[sp.Symbol, ...]:
    return tuple(sp.Symbol(f"{prefix}{i + 1}", **assumptions) for i in range(n))


def model_name(n_links: int, point_mass: bool) -> str:
    """Generated-code name of an arm: ``arm2pm`` (point mass) or ``arm3dm`` (distributed mass)."""
    return f"arm{n_links}{'pm' if point_mass else 'dm'}"


def christoffel_B(N: sp.Matrix, q: tuple, dq: tuple) -> sp.Matrix:
    """``B_kj = sum_i c_ijk q'_i`` with ``c_ijk = (dN_kj/dq_i + dN_ki/dq_j - dN_ij/dq_k) / 2``."""
    n = len(q)
    dN = [N.diff(qi) for qi in q]
    B = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            B[k, j] = sp.collect(sp.expand(sum(
                sp.Rational(1, 2) * (dN[i][k, j] + dN[j][k, i] - dN[k][i, j]) * dq[i] for i in range(n))),
                dq, sp.factor_terms)
    return B


def _trig_collect(expr: sp.Expr) -> sp.Expr:
    """Products of sines and cosines to sums (cos a cos b + sin a sin b -> cos(a - b)), grouped by trig term."""
    e = sp.expand(TR8(sp.expand(expr)))
    trig = sorted(e.atoms(sp.sin, sp.cos), key=sp.default_sort_key)
    return sp.collect(e, trig, sp.factor_terms)


def absolute_angle_trig(exprs: sp.Matrix, q: tuple) -> sp.Matrix:
    """Rewrite cos/sin of relative angle sums q_(j+1) + ... + q_k through the absolute angles
    theta_k = q1 + ... + qk: cos(theta_k - theta_j) = cos theta_k cos theta_j + sin theta_k sin theta_j.

    A chain of n links then needs 2n trig evaluations instead of up to n(n+1); the rewrite is kept
    only when it lowers the number of distinct trig terms (not for n = 2, where both need four).
    """
    index = {qk: k for k, qk in enumerate(q)}
    theta = [sum(q[: k + 1]) for k in range(len(q))]

    def span(arg):
        ks = sorted(index.get(t, -1) for t in sp.Add.make_args(arg))
        return (ks[0], ks[-1]) if ks[0] >= 0 and ks == list(range(ks[0], ks[-1] + 1)) else None

    rep = {}
    for t in exprs.atoms(sp.sin, sp.cos):
        sp_ = span(t.args[0])
        if sp_ is None or sp_[0] == 0:
            continue
        ck, sk = sp.cos(theta[sp_[1]]), sp.sin(theta[sp_[1]])
        cj, sj = sp.cos(theta[sp_[0] - 1]), sp.sin(theta[sp_[0] - 1])
        rep[t] = ck * cj + sk * sj if isinstance(t, sp.cos) else sk * cj - ck * sj
    out = exprs.xreplace(rep)
    return out if len(out.atoms(sp.sin, sp.cos)) < len(exprs.atoms(sp.sin, sp.cos)) else exprs


def coriolis_vector(arm: "ArmModel") -> sp.Matrix:
    """B(q, q') q', expanded and collected per trig term (fewer operations than the product)."""
    h = (arm.B * sp.Matrix(arm.dq)).applyfunc(sp.expand)
    trig = sorted(h.atoms(sp.sin, sp.cos), key=sp.default_sort_key)
    return h.applyfunc(lambda e: sp.collect(e, trig, sp.factor))


def planar_arm(n_links: int = 2, point_mass: bool = True) -> ArmModel:
    """The planar n-link revolute arm of SPEC §1 (joint axes along z, gravity along -y).

    Link i has mass m_i, length l_i, centre of mass at r_i from its joint and inertia I_i
    about it; ``point_mass=True`` sets r_i = l_i, I_i = 0 (the paper's arm for n = 2).
    """
    if not isinstance(n_links, int) or isinstance(n_links, bool) or n_links < 1:
        raise ModelError(f"n_links must be an integer >= 1 (got {n_links!r})")
    n = n_links
    q, dq = _vec("q", n, real=True), _vec("dq", n, real=True)
    m, l = _vec("m", n, positive=True), _vec("l", n, positive=True)
    g = sp.Symbol("g", positive=True)
    if point_mass:
        r, inertia = l, (sp.S.Zero,) * n
        params = m + l + (g,)
    else:
        r, inertia = _vec("r", n, positive=True), _vec("I", n, positive=True)
        params = m + l + r + inertia + (g,)

    theta = [sum(q[: i + 1]) for i in range(n)]          # absolute link angles
    omega = [sum(dq[: i + 1]) for i in range(n)]
    T, V = sp.S.Zero, sp.S.Zero
    for i in range(n):
        x = sum(l[j] * sp.cos(theta[j]) for j in range(i)) + r[i] * sp.cos(theta[i])
        y = sum(l[j] * sp.sin(theta[j]) for j in range(i)) + r[i] * sp.sin(theta[i])
        vx = sum(sp.diff(x, qk) * dqk for qk, dqk in zip(q, dq))
        vy = sum(sp.diff(y, qk) * dqk for qk, dqk in zip(q, dq))
        T += sp.Rational(1, 2) * m[i] * (vx**2 + vy**2) + sp.Rational(1, 2) * inertia[i] * omega[i] ** 2
        V += m[i] * g * y

    N = sp.Matrix(n, n, lambda a, b: _trig_collect(sp.diff(T, dq[a], dq[b])))
    B = christoffel_B(N, q, dq)
    G = sp.Matrix([sp.factor_terms(sp.expand(sp.diff(V, qi))) for qi in q])
    Fc, Fv = _vec("Fc", n, nonnegative=True), _vec("Fv", n, nonnegative=True)
    vs = sp.Symbol("vs", positive=True)
    F = sp.Matrix([Fc[i] * sp.tanh(dq[i] / vs) + Fv[i] * dq[i] for i in range(n)])
    return ArmModel(model_name(n, point_mass), n, point_mass, q, dq, params, T, V, N, B, G,
                    Fc + (vs,) + Fv, F)
