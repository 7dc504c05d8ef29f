"""Dominance with the 1 % tolerance (SPEC §12); every objective is lower-is-better.

Point a dominates b when a is no worse in every objective (within the tolerance) and better by
more than the tolerance in at least one. A claim "no law reaches a lower settling time at the
same torque" is false as soon as one point of another law dominates a point of the claimed front.
A censored objective (settling time beyond the horizon) is +inf: it dominates nothing finite.
"""
from __future__ import annotations

import math

from .rules import TIE_TOL


def _better(x: float, y: float, tol: float) -> bool:
    """x better (lower) than y by more than the tolerance."""
    if math.isinf(y) and not math.isinf(x):
        return True
    return not math.isinf(x) and x < y - tol * max(abs(x), abs(y))


def dominates(a, b, tol: float = TIE_TOL) -> bool:
    """a dominates b (sequences of objectives, lower is better)."""
    return all(not _better(y, x, tol) for x, y in zip(a, b)) and any(_better(x, y, tol) for x, y in zip(a, b))


def front(points) -> list[tuple]:
    """The points (finite tuples) not dominated, without tolerance, by another of the same set;
    sorted."""
    pts = [tuple(p) for p in points if all(v is not None and math.isfinite(v) for v in p)]
    return sorted({p for p in pts if not any(all(x <= y for x, y in zip(q, p)) and q != p for q in pts)})


def beaten(claimed, others: dict, tol: float = TIE_TOL) -> list[dict]:
    """Every (law, its point, the point of ``claimed`` it dominates); ``others``: {law: points}."""
    return [{"law": law, "point": list(p), "beats": list(c)}
            for law, pts in others.items() for p in pts for c in claimed if dominates(p, c, tol)]
