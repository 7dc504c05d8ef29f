"""Straight-line programs: SymPy expressions built from named intermediates.

Recursive algorithms (Newton–Euler, composite inertia) reuse each body's velocity, rotation and
force many times. Binding every intermediate to a fresh symbol keeps SymPy's expressions small
(no re-flattening of ever larger sums) and keeps the sharing visible to the CasADi bridge, which
translates each intermediate once.
"""
from __future__ import annotations

import sympy as sp


class Program:
    """An ordered list of definitions ``symbol := expr``; ``let`` appends one and returns its symbol.

    Numbers, symbols and their negations are returned as they are (nothing to share), so zeros and
    ones of the kinematics fold away instead of becoming intermediates. An expression defined
    before returns its existing symbol, so a program extended from another (``defs``) reuses its
    intermediates: running the kinematics again costs nothing."""

    def __init__(self, prefix: str = "_w", defs: tuple = ()):
        self.prefix = prefix
        self.defs: list[tuple[sp.Symbol, sp.Expr]] = list(defs)
        self._memo = {e: s for s, e in self.defs}

    def let(self, expr) -> sp.Expr:
        expr = sp.sympify(expr)
        if expr.is_Atom or (expr.is_Mul and len(expr.args) == 2 and expr.args[0] == -1 and expr.args[1].is_Atom):
            return expr
        s = self._memo.get(expr)
        if s is None:
            s = self._memo[expr] = sp.Symbol(f"{self.prefix}{len(self.defs)}", real=True)
            self.defs.append((s, expr))
        return s

    def vec(self, exprs) -> list[sp.Expr]:
        return [self.let(e) for e in exprs]

    def extend(self, defs) -> None:
        """Append definitions made by another program under the names this one would give them."""
        for s, e in defs:
            self.defs.append((s, e))
            self._memo.setdefault(e, s)


def needed(defs, outputs) -> tuple[tuple[sp.Symbol, sp.Expr], ...]:
    """The definitions ``outputs`` depend on, in program order (dead code removed)."""
    index = {s: i for i, (s, _) in enumerate(defs)}
    want = set()
    stack = [s for out in outputs for s in _free(out) if s in index]
    while stack:
        s = stack.pop()
        if s in want:
            continue
        want.add(s)
        stack.extend(t for t in defs[index[s]][1].free_symbols if t in index and t not in want)
    return tuple(d for d in defs if d[0] in want)


def _free(out) -> set:
    if isinstance(out, (list, tuple)):
        return set().union(*(_free(o) for o in out)) if out else set()
    return out.free_symbols


def inline(expr, defs) -> sp.Expr:
    """``expr`` with every intermediate substituted (for symbolic checks on small chains)."""
    table = {}
    for s, e in defs:
        table[s] = e.xreplace(table)
    return expr.xreplace(table)


def jacobian(prog: Program, exprs, wrt) -> sp.Matrix:
    """``d exprs / d wrt`` of ``prog``'s straight-line program, by :func:`reverse` where there are
    fewer expressions than symbols to differentiate by (the joint torques by (q, q'): about a fifth
    fewer operations than forward mode on the UR5, Panda and iiwa), else by :func:`forward`."""
    exprs = list(exprs)
    return reverse(prog, exprs, wrt) if len(exprs) < len(wrt) else forward(prog, exprs, wrt)


def forward(prog: Program, exprs, wrt) -> sp.Matrix:
    """``d exprs / d wrt`` by forward-mode differentiation of ``prog``'s straight-line program:
    each intermediate's derivative along each symbol of ``wrt`` it depends on becomes one new
    intermediate (chain rule over SymPy's derivative of its one small expression). Symbols that
    are neither in ``wrt`` nor defined in ``prog`` are held constant."""
    exprs = list(exprs)
    index = {s: e for s, e in prog.defs}
    dot = {w: {i: sp.S.One} for i, w in enumerate(wrt)}

    def tangent(e):
        acc = {}
        for t in sorted(e.free_symbols & dot.keys(), key=sp.default_sort_key):
            d = _let_diff(prog, e, t)
            for i, dt in dot[t].items():
                acc.setdefault(i, []).append(sp.Mul(d, dt))
        return {i: v for i, v in ((i, sp.Add(*terms)) for i, terms in acc.items()) if v != 0}

    for s, _ in needed(prog.defs, exprs):
        d = tangent(index[s])
        if d:
            dot[s] = {i: prog.let(v) for i, v in d.items()}
    J = sp.zeros(len(exprs), len(wrt))
    for r, e in enumerate(exprs):
        for i, v in tangent(sp.sympify(e)).items():
            J[r, i] = prog.let(v)
    return J


def reverse(prog: Program, exprs, wrt) -> sp.Matrix:
    """``d exprs / d wrt`` by reverse-mode differentiation of ``prog``'s straight-line program: one
    sweep per expression from it back to ``wrt``, each intermediate's adjoint one new intermediate;
    the local partial derivatives of each definition are made once and shared by the sweeps.
    The program's cos(x) and sin(x) of a symbol x of ``wrt`` are not swept: a definition that uses
    them gets one partial by x (a rotated component's is its partner component), so each use adds
    one product to x's adjoint instead of one to each of cos and sin (6 to 8 % fewer operations
    for the UR5's, Panda's and iiwa's derivatives). Symbols that are neither in ``wrt`` nor defined
    in ``prog`` are held constant."""
    exprs = [sp.sympify(e) for e in exprs]
    col = {w: i for i, w in enumerate(wrt)}
    active, defs, trig = set(col), [], {}
    for s, e in needed(prog.defs, exprs):              # the definitions that depend on wrt
        if e.free_symbols & active:
            active.add(s)
            if isinstance(e, (sp.cos, sp.sin)) and e.args[0] in col:
                trig[s] = e
            else:
                defs.append((s, e))
    partials: dict = {}

    def through(e):
        """(symbol, partial) of ``e``; those by cos(x) and sin(x) of a ``wrt`` symbol x as one by x."""
        out: dict = {}
        for t in sorted(e.free_symbols & active, key=sp.default_sort_key):
            if t in trig:
                x = trig[t].args[0]
                out.setdefault(x, []).append(derivative(e, t) * sp.diff(trig[t], x))
            else:
                out.setdefault(t, []).append(derivative(e, t))
        return [(t, _let_partial(prog, sp.Add(*ds))) for t, ds in out.items()]

    def local(s, e):
        if s not in partials:
            partials[s] = through(e)
        return partials[s]

    J = sp.zeros(len(exprs), len(wrt))
    for r, e in enumerate(exprs):
        adj: dict = {}
        for t, d in through(e):
            adj.setdefault(t, []).append(d)
        for s, es in reversed(defs):
            terms = adj.pop(s, None)
            if terms is None:
                continue
            a = prog.let(sp.Add(*terms))
            if a == 0:
                continue
            for t, d in local(s, es):
                adj.setdefault(t, []).append(sp.Mul(a, d))
        for t, terms in adj.items():
            if t in col:
                J[r, col[t]] = prog.let(sp.Add(*terms))
    return J


def _let_partial(prog: Program, d):
    """A partial derivative ``d`` as an intermediate, the functions of the program (sin, cos of
    q) replaced by theirs."""
    if not d.is_Atom:
        d = prog.let(d.xreplace({f: prog._memo[f] for f in d.atoms(sp.Function) if f in prog._memo}))
    return d


def _let_diff(prog: Program, e, t):
    """``d e / d t`` as an intermediate (:func:`_let_partial`)."""
    return _let_partial(prog, derivative(e, t))


def derivative(e, t):
    """``d e / d t``: sums and products term by term (SymPy's ``diff`` builds a Derivative first,
    which costs a hundred times more on the program's short polynomials), the rest by ``diff``."""
    if e == t:
        return sp.S.One
    if t not in e.free_symbols:
        return sp.S.Zero
    if e.is_Add:
        return sp.Add(*[derivative(a, t) for a in e.args])
    if e.is_Mul:
        a = e.args
        return sp.Add(*[sp.Mul(*a[:i], derivative(x, t), *a[i + 1:]) for i, x in enumerate(a) if t in x.free_symbols])
    if e.is_Pow and e.exp.is_Number:
        return e.exp * e.base ** (e.exp - 1) * derivative(e.base, t)
    return sp.diff(e, t)
