"""Verdicts on the paper's claims, from numbers, with a stated tie tolerance (one definition for
RESULTS.md, the campaign summaries and notebooks/section4.md).

Two values tie when they differ by at most ``TIE_TOL`` relative to the larger magnitude: a
difference in the fourth digit of a settling time or an integral index is not a win.
"""
from __future__ import annotations

import math

TIE_TOL = 0.01
"""Relative tie tolerance (1 %)."""


def ties(a: float, b: float, tol: float = TIE_TOL) -> bool:
    """|a - b| <= tol max(|a|, |b|)."""
    return abs(a - b) <= tol * max(abs(a), abs(b))


def best(values: dict, lower: bool = True, tol: float = TIE_TOL) -> list:
    """Keys whose value ties with the best one (lowest when ``lower``); NaN/None never best."""
    ok = {k: v for k, v in values.items() if v is not None and math.isfinite(v)}
    if not ok:
        return []
    top = min(ok.values()) if lower else max(ok.values())
    return [k for k, v in ok.items() if ties(v, top, tol)]


def smallest(values: dict, key, tol: float = TIE_TOL) -> str:
    """'yes' (``key`` alone is smallest beyond the tolerance), 'tie' (within it of the smallest)
    or 'no'."""
    b = best(values, True, tol)
    return "no" if key not in b else ("yes" if len(b) == 1 else "tie")


def table(claims) -> str:
    """Markdown table of (claim, verdict, evidence) rows, with the tolerance stated."""
    lines = ["| claim | holds here | evidence |", "|---|---|---|"]
    lines += [f"| {c} | {v} | {e} |" for c, v, e in claims]
    lines.append("")
    lines.append(f"Verdicts: 'tie' = within {TIE_TOL:.0%} of the best (runtime.verdicts.TIE_TOL).")
    return "\n".join(lines) + "\n"


def yes_no(ok: bool) -> str:
    return "yes" if ok else "no"
