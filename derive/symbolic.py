"""Shared symbolic building blocks: the signed power sig^r and the non-singular rewrite.

``sig(x, r) = |x|^r sign(x)`` is a SymPy function with its own derivative,
``d/dx sig^r(x) = r |x|^(r-1)``, so that surfaces built from it differentiate
without DiracDelta or sign(x)/x artefacts.
"""
from __future__ import annotations

import sympy as sp


class sig(sp.Function):
    """Signed power ``sig^r(x) = |x|^r sign(x)`` (``sign(0) = 0``)."""

    nargs = 2

    @classmethod
    def eval(cls, x, r):
        if r == 0:
            return sp.sign(x)
        if r == 1:
            return x
        if x.is_zero:
            return sp.S.Zero

    def fdiff(self, argindex=1):
        x, r = self.args
        if argindex == 1:
            return r * sp.Abs(x) ** (r - 1)
        raise sp.ArgumentIndexError(self, argindex)

    def _latex(self, printer):
        x, r = self.args
        return r"\operatorname{sig}^{%s}\left(%s\right)" % (printer._print(r), printer._print(x))


class SingularError(ValueError):
    """A derived expression keeps a negative power of |x| (it would divide by zero at x = 0)."""


def _monomials(e: sp.Expr, A: sp.Symbol, sigma: sp.Symbol) -> list[tuple[sp.Expr, sp.Expr, sp.Expr]]:
    """Split ``e`` into terms ``c A^k sigma^j`` as ``(c, k, j)``; c is free of A and sigma."""
    if not (e.has(A) or e.has(sigma)):
        return [(e, sp.S.Zero, sp.S.Zero)]
    if e == A:
        return [(sp.S.One, sp.S.One, sp.S.Zero)]
    if e == sigma:
        return [(sp.S.One, sp.S.Zero, sp.S.One)]
    if e.is_Add:
        return [m for arg in e.args for m in _monomials(arg, A, sigma)]
    if e.is_Mul:
        out = [(sp.S.One, sp.S.Zero, sp.S.Zero)]
        for factor in e.args:
            out = [(c1 * c2, k1 + k2, j1 + j2) for c1, k1, j1 in out for c2, k2, j2 in _monomials(factor, A, sigma)]
        return out
    if e.is_Pow:
        base, ex = e.args
        terms = _monomials(base, A, sigma)
        if not ex.has(A) and not ex.has(sigma) and len(terms) == 1:
            c, k, j = terms[0]
            return [(c**ex, k * ex, j * ex)]
        if ex.is_Integer and ex > 0:
            return _monomials(sp.expand(e, deep=False), A, sigma)
    raise SingularError(f"cannot separate the error from {e}")


def nonsingular(expr: sp.Expr, x: sp.Symbol, conditions: dict[sp.Symbol, tuple]) -> sp.Expr:
    """Rewrite ``expr`` so that ``x`` appears only through non-negative powers of |x|.

    Substitutes ``x = sigma A`` and ``|x| = A`` (A > 0, sigma^2 = 1), merges the
    powers of A in every term, and maps ``sigma A^k`` back to ``sig^k(x)`` and
    ``A^k`` to ``|x|^k``. Each exponent k must be provably >= 0 for every gain in
    ``conditions`` (``{symbol: (low, high)}`` open intervals); otherwise
    :class:`SingularError`: the expression would divide by zero at ``x = 0``.
    """
    A = sp.Symbol("A_abs", positive=True)
    sigma = sp.Symbol("sigma_sgn", nonzero=True)
    e = expr.subs(sp.Abs(x), A).subs(sp.sign(x), sigma).subs(x, sigma * A)
    e = e.replace(lambda t: isinstance(t, sig), lambda t: sigma * t.args[0].subs(sigma, 1) ** t.args[1])
    collected: dict[tuple, sp.Expr] = {}
    for c, k, j in _monomials(e, A, sigma):
        key = (sp.simplify(k), int(j) % 2)
        collected[key] = collected.get(key, sp.S.Zero) + c
    out = sp.S.Zero
    for (k, odd), c in collected.items():
        if not _provably_nonneg(k, conditions):
            raise SingularError(f"exponent {k} of |{x}| may be negative")
        out += sp.factor_terms(c) * (sig(x, k) if odd else sp.Abs(x) ** k)
    return out


def _provably_nonneg(k: sp.Expr, conditions: dict[sp.Symbol, tuple]) -> bool:
    """True when ``k >= 0`` holds for every gain in its open interval (checked at the corners)."""
    conditions = dict(conditions)
    for key in [c for c in conditions if not c.is_Symbol]:  # e.g. p/q: treat as one gain
        d = sp.Dummy("ratio")
        k = k.subs(key, d)
        conditions[d] = conditions.pop(key)
    if k.is_number:
        return bool(k >= 0)
    syms = sorted(k.free_symbols, key=lambda s: s.name)
    if any(s not in conditions for s in syms) or not k.is_polynomial(*syms) or sp.Poly(k, *syms).total_degree() > 1:
        return False
    # k is affine in the gains: its minimum over a box is at a corner.
    import itertools
    for corner in itertools.product(*[conditions[s] for s in syms]):
        if sp.N(k.subs(dict(zip(syms, corner)))) < 0:
            return False
    return True
