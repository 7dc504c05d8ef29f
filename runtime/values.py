"""Checked user values: numbers, per-joint vectors and known keys, each error naming the field.

One definition for scenarios, robot parameters and campaigns, so that every command words a bad
value the same way ("<field> must be ..."), with a "did you mean" for an unknown key.
"""
from __future__ import annotations

import difflib
import math


class ScenarioError(ValueError):
    """A scenario field is missing, malformed or out of range (the message names it)."""


def unknown(key: str, where: str, known) -> ScenarioError:
    """The error for an unknown ``key`` (full name ``where``), suggesting the closest known one."""
    close = difflib.get_close_matches(key, list(known), n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]!r}?" if close else f" (known: {', '.join(sorted(known))})"
    return ScenarioError(f"unknown scenario key {where!r}{hint}")


def number(value, where: str, low: float | None = None, strict: bool = True) -> float:
    """``value`` as a finite float, > ``low`` (>= when not ``strict``)."""
    if value is None:
        raise ScenarioError(f"{where} is not set (a number is needed)")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where} must be a number (got {value!r})")
    if not math.isfinite(value):
        raise ScenarioError(f"{where} must be finite (got {value})")
    if low is not None and (value <= low if strict else value < low):
        raise ScenarioError(f"{where} must be {'>' if strict else '>='} {low:g} (got {value:g})")
    return float(value)


def vector(value, where: str, n: int, low: float | None = None, strict: bool = True) -> list[float]:
    """A list of ``n`` numbers (each as :func:`number`)."""
    if not isinstance(value, list) or len(value) != n:
        raise ScenarioError(f"{where} must be a list of {n} numbers (got {value!r})")
    return [number(v, f"{where}[{i}]", low, strict) for i, v in enumerate(value)]


def table(parent: dict, key: str, where: str | None = None) -> dict:
    """``parent[key]`` that must be a TOML table."""
    value = parent.get(key)
    if not isinstance(value, dict):
        raise ScenarioError(f"[{where or key}] must be a table")
    return value


def keys(section: dict, known, where: str) -> None:
    """Every key of ``section`` must be one of ``known``."""
    for key in section:
        if key not in known:
            raise unknown(key, f"{where}.{key}" if where else key, known)
