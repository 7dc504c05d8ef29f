"""Plain data describing one function to generate: named inputs, outputs, linear solves.

This is what the derivation hands to the SymPy->CasADi bridge and to the tests'
lambdify reference, so both evaluate exactly the same mathematics.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp


@dataclass(frozen=True)
class Solve:
    """The columns ``A^-1 b`` (kept unexpanded: a linear solve, not a symbolic inverse).

    ``symmetric``: A is symmetric positive definite (a mass matrix), solved by LDL^T; ``order``
    which end of a mass matrix the factorisation starts from: ``"root"`` (L D L^T, the first
    joint) or ``"tip"`` (L^T D L, the last joint: shorter dependency chains after the
    composite-rigid-body recursion, ``bridge._ldl``)."""

    A: sp.Matrix
    b: sp.Matrix
    symmetric: bool = False
    order: str = "root"

    def __post_init__(self):
        if self.order not in ("root", "tip"):
            raise ValueError(f"Solve: order must be 'root' or 'tip' (got {self.order!r})")
        if self.order == "tip" and not self.symmetric:
            raise ValueError("Solve: order='tip' needs symmetric=True (it orders an LDL^T factorisation)")

    @property
    def shape(self):
        return self.b.shape


def matrices(outputs, solves=()) -> list[sp.Matrix]:
    """Every matrix that outputs ``(name, matrix or Solve)`` and solves ``(symbols, Solve)`` use
    (a Solve: its A and b), e.g. to keep only the intermediates they need."""
    items = [o for _, o in solves] + [o for _, o in outputs]
    return [m for o in items for m in ((o.A, o.b) if isinstance(o, Solve) else (o,))]


@dataclass(frozen=True)
class Port:
    """A named input: a column of symbols (entry names = symbol names) or a matrix output."""

    name: str
    symbols: tuple[sp.Symbol, ...]
    labels: tuple[str, ...] | None = None       # entry names when they are not the symbols' (URDF joints)

    @property
    def entries(self) -> list[str]:
        return list(self.labels) if self.labels is not None else [s.name for s in self.symbols]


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
    defs: tuple = ()                         # intermediates (symbol, expr), in order; one that uses a
                                             # solve's symbols (directly or not) is evaluated after the solves
    constants: tuple = ()                    # (symbol, number) pairs: symbols of the derivation fixed to
                                             # numbers (baked parameters), not inputs

    def free_symbols_ok(self) -> None:
        """Every symbol the outputs use must be an input (a check on the derivation)."""
        known = {s for p in self.inputs for s in p.symbols} | {s for syms, _ in self.solves for s in syms} | \
            {s for s, _ in self.constants}
        for s, e in self.defs:
            extra = sorted(t.name for t in e.free_symbols - known)
            if extra:
                raise ValueError(f"{self.name}: intermediate {s} uses symbols that are not defined before it: {extra}")
            known.add(s)
        used = set().union(*(m.free_symbols for m in matrices(self.outputs, self.solves)))
        extra = sorted(s.name for s in used - known)
        if extra:
            raise ValueError(f"{self.name}: outputs use symbols that are not inputs: {extra}")


def joint_symbols(robot, prefix: str) -> tuple[sp.Symbol, ...]:
    """One symbol per joint of ``robot``: ``<prefix>1..n`` (planar) or ``<prefix>_<joint>`` (URDF)."""
    if robot.source == "urdf":
        return tuple(sp.Symbol(f"{prefix}_{s.name[2:]}", real=True) for s in robot.q)
    return tuple(sp.Symbol(f"{prefix}{i + 1}", real=True) for i in range(robot.n))


def joint_port(robot, name: str, symbols) -> Port:
    """A per-joint input; a URDF robot's entries are its joint names (SPEC §8)."""
    return Port(name, tuple(symbols), robot.joints if robot.source == "urdf" else None)


def dynamics_ports(robot) -> tuple[Port, ...]:
    """The inputs of the forward dynamics: q, dq, tau (per joint), p_arm, p_friction."""
    return (joint_port(robot, "q", robot.q), joint_port(robot, "dq", robot.dq),
            joint_port(robot, "tau", joint_symbols(robot, "tau")), Port("p_arm", robot.params),
            Port("p_friction", robot.friction_params))
