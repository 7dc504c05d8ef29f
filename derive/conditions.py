"""Gain conditions as open intervals on expressions of the gains, checked before code is generated."""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp


class GainError(ValueError):
    """A gain or model parameter violates its condition (the message names both)."""


@dataclass(frozen=True)
class Condition:
    """``low < expr < high`` (``high`` may be ``sp.oo``); ``expr`` is a gain or a combination."""

    expr: sp.Expr
    low: sp.Expr
    high: sp.Expr = sp.oo

    def text(self) -> str:
        """Human-readable form, e.g. ``1 < b < 2`` or ``a - b > 0``."""
        if self.high == sp.oo:
            return f"{self.expr} > {self.low}"
        return f"{self.low} < {self.expr} < {self.high}"

    def check(self, values: dict[str, float]) -> None:
        """Raise :class:`GainError` unless the condition holds for ``values`` (by symbol name)."""
        missing = sorted(s.name for s in self.expr.free_symbols if s.name not in values)
        if missing:
            raise GainError(f"{missing[0]} is missing (needed for {self.text()})")
        v = float(self.expr.subs({s: values[s.name] for s in self.expr.free_symbols}))
        if not (float(self.low) < v < float(self.high)):
            what = self.expr if self.expr.is_Symbol else f"{self.expr} = {v:g}"
            raise GainError(f"{what} violates {self.text()} (got {v:g})" if self.expr.is_Symbol
                            else f"{what} violates {self.text()}")

    def interval(self) -> tuple:
        return (self.low, self.high)


def positive(*symbols: sp.Symbol) -> tuple[Condition, ...]:
    return tuple(Condition(s, sp.S.Zero) for s in symbols)


def check_all(conditions, values: dict[str, float]) -> None:
    """Check every condition; the first violated one raises :class:`GainError`."""
    for c in conditions:
        c.check(values)
