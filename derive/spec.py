"""Plain data describing one function to generate: named inputs, outputs, linear solves.

This is what the derivation hands to the SymPy->CasADi bridge and to the tests'
lambdify reference, so both evaluate exactly the same mathematics.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp


@dataclass(frozen=True)
class Solve:
    """The column ``A^-1 b`` (kept unexpanded: a linear solve, not a symbolic inverse).

    ``symmetric``: A is symmetric positive definite (a mass matrix), solved by LDL^T."""

    A: sp.Matrix
    b: sp.Matrix
    symmetric: bool = False

    @property
    def shape(self):
        return self.b.shape


@dataclass(frozen=True)
class Port:
    """A named input: a column of symbols (entry names = symbol names) or a matrix output."""

    name: str
    symbols: tuple[sp.Symbol, ...]

    @property
    def entries(self) -> list[str]:
        return [s.name for s in self.symbols]


@dataclass(frozen=True)
class FunctionSpec:
    """One generated function ``name(inputs...) -> outputs...``; outputs are Matrix or Solve."""

    name: str
    doc: str
    inputs: tuple[Port, ...]
    outputs: tuple[tuple[str, object], ...]
    output_entries: dict | None = None      # output name -> entry names, where meaningful
    # auxiliary columns: (symbols, Solve) pairs, in order; each binds its symbols to the solve's
    # entries, usable by later solves and by the outputs (one linear solve, never an inverse)
    solves: tuple[tuple[tuple[sp.Symbol, ...], Solve], ...] = ()

    def free_symbols_ok(self) -> None:
        """Every symbol the outputs use must be an input (a check on the derivation)."""
        known = {s for p in self.inputs for s in p.symbols} | {s for syms, _ in self.solves for s in syms}
        used = set()
        for out in [o for _, o in self.solves] + [o for _, o in self.outputs]:
            mats = (out.A, out.b) if isinstance(out, Solve) else (out,)
            for m in mats:
                used |= m.free_symbols
        extra = sorted(s.name for s in used - known)
        if extra:
            raise ValueError(f"{self.name}: outputs use symbols that are not inputs: {extra}")
