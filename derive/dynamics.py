"""Lagrangian dynamics (SPEC §1): N = d^2 T/dq'^2, B from Christoffel symbols, G = dV/dq,
and the trigonometric rewrites that make the planar family's expressions cheap.

Everything is derived from the kinetic and potential energy; nothing is typed in.
"""
from __future__ import annotations

import sympy as sp
from sympy.simplify.fu import TR8


def lagrangian(T: sp.Expr, V: sp.Expr, q: tuple, dq: tuple) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """N = d^2 T / dq'^2 (trig products collected), B by Christoffel symbols, G = dV/dq."""
    n = len(q)
    N = sp.Matrix(n, n, lambda a, b: _trig_collect(sp.diff(T, dq[a], dq[b])))
    B = christoffel_B(N, q, dq)
    G = sp.Matrix([sp.factor_terms(sp.expand(sp.diff(V, qi))) for qi in q])
    return N, B, G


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


def coriolis_vector(B: sp.Matrix, dq: tuple) -> sp.Matrix:
    """B(q, q') q', expanded and collected per trig term (fewer operations than the product)."""
    h = (B * sp.Matrix(dq)).applyfunc(sp.expand)
    trig = sorted(h.atoms(sp.sin, sp.cos), key=sp.default_sort_key)
    return h.applyfunc(lambda e: sp.collect(e, trig, sp.factor))
