"""SymPy -> CasADi SX translation of :class:`~ftsmc.derive.spec.FunctionSpec`.

``sig^r(x)`` becomes ``sign(x) * pow(fabs(x), r)``, specialised where r is a constant
(``x*fabs(x)``, ``sign(x)*sqrt(fabs(x))``, ``x*sqrt(fabs(x))``). A non-integer power of a
base that may be negative is refused: it would be NaN in C.
"""
from __future__ import annotations

import casadi as ca
import sympy as sp

from .spec import FunctionSpec, Solve
from .symbolic import sig

# SX.binary: the same node as ``x + y`` / ``x * y`` (the same simplifications), about 7x faster
# from Python than the overloaded operators (which try every matrix type first)
_ADD = lambda x, y: ca.SX.binary(ca.OP_ADD, x, y)                                                # noqa: E731
_MUL = lambda x, y: ca.SX.binary(ca.OP_MUL, x, y)                                                # noqa: E731
_UNARY = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.atan: ca.atan, sp.tanh: ca.tanh,
    sp.exp: ca.exp, sp.log: ca.log, sp.Abs: ca.fabs, sp.sign: ca.sign, sp.asin: ca.asin, sp.acos: ca.acos,
}


class BridgeError(ValueError):
    """An expression the bridge cannot translate safely."""


def _nonnegative(e: sp.Expr) -> bool:
    return bool(e.is_nonnegative) or isinstance(e, sp.Abs)


class _Translator:
    """SymPy -> SX, each expression once. Sums and products are folded in the order their terms
    become available (``depth``: the longest chain of operations behind each value), the latest
    last: a recursion's running sum (a body's force plus its child's) then stays one operation
    deep per step instead of a whole sum deep, which halves the critical path of the Newton–Euler
    pass (82 to 45 operations on the iiwa) for the same operations."""

    def __init__(self, symbols: dict[sp.Symbol, ca.SX]):
        self.memo: dict[sp.Expr, ca.SX] = dict(symbols)
        self.depth: dict[sp.Expr, int] = {}

    def __call__(self, e: sp.Expr) -> ca.SX:
        hit = self.memo.get(e)
        if hit is None:
            hit = self.memo[e] = self._translate(e)
        return hit

    def define(self, s: sp.Symbol, e: sp.Expr) -> None:
        """The intermediate ``s := e``."""
        self.memo[s] = self(e)
        self.depth[s] = self._depth(e)

    def _depth(self, e: sp.Expr) -> int:
        d = self.depth.get(e)
        if d is None:
            d = self.depth[e] = 0 if not e.args else 1 + max(self._depth(a) for a in e.args)
        return d

    def _ready(self, a: sp.Expr) -> int:
        """When ``a`` is available: its depth, once translated (a sum's depth is its fold's)."""
        self(a)
        return self._depth(a)

    def _fold(self, e: sp.Expr, op) -> ca.SX:
        terms = sorted(e.args, key=self._ready)          # stable: SymPy's order among equals
        out, d = self(terms[0]), self._depth(terms[0])
        for a in terms[1:]:
            out, d = op(out, self(a)), max(d, self._depth(a)) + 1
        self.depth[e] = d
        return out

    def _pow(self, base: sp.Expr, ex: sp.Expr) -> ca.SX:
        b = self(base)
        if ex.is_Integer:
            k = int(ex)
            if k == -1:
                return 1 / b
            if k == 2:
                return b * b
            return ca.constpow(b, k) if k >= 0 else 1 / ca.constpow(b, -k)
        if not _nonnegative(base):
            raise BridgeError(f"power {ex} of a possibly negative base {base}")
        if ex == sp.Rational(1, 2):
            return ca.sqrt(b)
        if ex == sp.Rational(-1, 2):
            return 1 / ca.sqrt(b)
        return ca.power(b, self(ex)) if not ex.is_number else ca.constpow(b, float(ex))

    def _sig(self, x: sp.Expr, r: sp.Expr) -> ca.SX:
        xs = self(x)
        if r == 2:
            return xs * ca.fabs(xs)
        if r == sp.Rational(1, 2):
            return ca.sign(xs) * ca.sqrt(ca.fabs(xs))
        if r == sp.Rational(3, 2):
            return xs * ca.sqrt(ca.fabs(xs))
        exponent = float(r) if r.is_number else self(r)
        return ca.sign(xs) * ca.power(ca.fabs(xs), exponent)

    def _translate(self, e: sp.Expr) -> ca.SX:
        if e.is_Number:
            return ca.SX(float(e))
        if e is sp.pi:
            return ca.SX(float(sp.pi))
        if e.is_Symbol:
            raise BridgeError(f"symbol {e} is not an input")
        if e.is_Add:
            return self._fold(e, _ADD)
        if e.is_Mul:
            return self._fold(e, _MUL)
        if e.is_Pow:
            return self._pow(*e.args)
        if isinstance(e, sig):
            return self._sig(*e.args)
        if isinstance(e, (sp.Max, sp.Min)):
            f = ca.fmax if isinstance(e, sp.Max) else ca.fmin
            out = self(e.args[0])
            for a in e.args[1:]:
                out = f(out, self(a))
            return out
        if e.func in _UNARY:
            return _UNARY[e.func](self(e.args[0]))
        raise BridgeError(f"no CasADi translation for {e.func.__name__}")


def _matrix(tr: _Translator, m: sp.Matrix) -> ca.SX:
    rows, cols = m.shape
    out = ca.SX(rows, cols)
    for i in range(rows):
        for j in range(cols):
            out[i, j] = tr(m[i, j])
    return out


def _ldl(A: ca.SX, order: str = "root") -> tuple[list, list]:
    """Dense factorisation of a symmetric positive definite A without square roots, (L below the
    diagonal, D): ``order="root"`` A = L D L^T eliminating from the first row; ``"tip"`` A = L^T D L
    eliminating from the last (Featherstone's LTDL, 2005). For a mass matrix the last row (the tip
    body's) is the first the composite-rigid-body recursion completes, so the tip order starts
    while the recursion runs instead of after it."""
    n = A.shape[0]
    L = [[None] * n for _ in range(n)]
    D = [None] * n
    if order == "tip":                  # sums fold the earliest-ready terms first, the latest last
        for k in reversed(range(n)):
            later = list(reversed(range(k + 1, n)))
            D[k] = A[k, k] - sum((L[m][k] * L[m][k] * D[m] for m in later), ca.SX(0))
            for j in range(k):
                L[k][j] = (A[k, j] - sum((L[m][k] * L[m][j] * D[m] for m in later), ca.SX(0))) / D[k]
        return L, D
    for j in range(n):
        D[j] = A[j, j] - sum((L[j][k] * L[j][k] * D[k] for k in range(j)), ca.SX(0))
        for i in range(j + 1, n):
            L[i][j] = (A[i, j] - sum((L[i][k] * L[j][k] * D[k] for k in range(j)), ca.SX(0))) / D[j]
    return L, D


def ldl_solve(A: ca.SX, b: ca.SX, order: str = "root") -> ca.SX:
    """``A^-1 b`` for a symmetric positive definite A by a dense factorisation (:func:`_ldl`): no
    square roots and about a fifth of the operations of CasADi's generic (QR) solve at n = 6.
    Every column of ``b`` is solved with the one factorisation."""
    L, D = _ldl(A, order)
    return ca.horzcat(*[_substitute(L, D, b[:, c], order) for c in range(b.shape[1])])


def ldl_inverse(A: ca.SX, order: str = "root") -> ca.SX:
    """``A^-1`` of a symmetric positive definite A: column c's last substitution stops at the
    diagonal, the entries beyond it are the mirror of the others (the Panda's N^-1: 274 against
    454 instructions solving against the identity)."""
    L, D = _ldl(A, order)
    n = len(D)
    X = [[None] * n for _ in range(n)]
    for c in range(n):
        x = _substitute(L, D, ca.SX.eye(n)[:, c], order, stop=c)
        for i in (range(c, n) if order == "root" else range(c + 1)):
            X[i][c] = X[c][i] = x[i]
    return ca.vertcat(*[ca.horzcat(*row) for row in X])


def _substitute(L, D, b: ca.SX, order: str = "root", stop: int | None = None) -> ca.SX:
    """``A^-1 b`` for one column of b, A factored by :func:`_ldl` in ``order``: two triangular
    substitutions and the diagonal. The second substitution stops at entry ``stop`` (the entries
    it would compute after it are left zero)."""
    n = len(D)
    y, x = [None] * n, [ca.SX(0)] * n
    if order == "tip":                  # L^T y = b from the last row, then L x = y / D from the first
        for k in reversed(range(n)):
            y[k] = b[k] - sum((L[m][k] * y[m] for m in reversed(range(k + 1, n))), ca.SX(0))
        for k in range(n if stop is None else stop + 1):
            x[k] = y[k] / D[k] - sum((L[k][j] * x[j] for j in range(k)), ca.SX(0))
        return ca.vertcat(*x)
    for i in range(n):
        y[i] = b[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))
    for i in reversed(range(stop or 0, n)):
        x[i] = y[i] / D[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))
    return ca.vertcat(*x)


def _after_solves(spec: FunctionSpec) -> set:
    """The intermediates that use a solve's symbols (directly or through others): evaluated after the solves."""
    later = {s for syms, _ in spec.solves for s in syms}
    for s, e in spec.defs:
        if e.free_symbols & later:
            later.add(s)
    return later - {s for syms, _ in spec.solves for s in syms}


def to_casadi(spec: FunctionSpec) -> ca.Function:
    """A CasADi SX Function with the spec's named inputs and outputs (same order)."""
    spec.free_symbols_ok()
    sx_inputs, table = [], {}
    for port in spec.inputs:
        v = ca.SX.sym(port.name, len(port.symbols))
        sx_inputs.append(v)
        for k, s in enumerate(port.symbols):
            table[s] = v[k]
    for s, value in spec.constants:              # folded by CasADi as the program is translated
        table[s] = ca.SX(float(value))
    tr = _Translator(table)
    later = _after_solves(spec)
    for s, e in spec.defs:
        if s not in later:
            tr.define(s, e)

    def solve(out: Solve) -> ca.SX:
        A = _matrix(tr, out.A)
        if not out.symmetric:
            return ca.solve(A, _matrix(tr, out.b))
        if out.b == sp.eye(out.A.shape[0]):
            return ldl_inverse(A, out.order)
        return ldl_solve(A, _matrix(tr, out.b), out.order)

    for syms, out in spec.solves:
        v = solve(out)
        d = max(tr._depth(x) for m in (out.A, out.b) for x in m) + 4 * out.A.shape[0]   # the factorisation's chain
        for k, s in enumerate(syms):
            tr.memo[s], tr.depth[s] = v[k], d
    for s, e in spec.defs:
        if s in later:
            tr.define(s, e)
    outs = [solve(out) if isinstance(out, Solve) else ca.densify(_matrix(tr, out)) for _, out in spec.outputs]
    return ca.Function(spec.name, sx_inputs, outs,
                       [p.name for p in spec.inputs], [name for name, _ in spec.outputs], {"cse": True})
