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
