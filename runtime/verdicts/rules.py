"""The verdict words, the 1 % tie tolerance and the claim record (SPEC §12), shared by every claim.

A claim is a dict ``{"id", "controller", "robot", "campaign", "verdict", "statistic", "claim",
"evidence"}``: ``id`` names what is claimed (``fastest_settling``, ``fixed_time``, ...), ``verdict``
is one of :data:`VERDICTS`, ``statistic`` holds the numbers it rests on (JSON-able: a quantity
beyond the horizon is the string "> H", an infinite ratio "inf"), ``claim`` and ``evidence`` say
the same in words for the Markdown tables.
"""
from __future__ import annotations

import math

TIE_TOL = 0.01
"""Relative tie tolerance (1 %): a difference in the fourth digit is not a win."""

MIN_SAMPLES = 8
"""Samples (draws, cases) a yes/no resting on a statistic over samples needs (docs/verdicts.md):
with 8 the exact sign test can reach p = 2^-8, below 0.05/6 (Holm over six opponents); with fewer
the verdict is "inconclusive", saying so."""

VERDICTS = ("yes", "no", "tie", "inconclusive", "partly", "cannot be told apart")


def ties(a: float, b: float, tol: float = TIE_TOL) -> bool:
    """|a - b| <= tol max(|a|, |b|)."""
    return abs(a - b) <= tol * max(abs(a), abs(b))


def finite(v) -> bool:
    return v is not None and not isinstance(v, str) and math.isfinite(v)


def best(values: dict, lower: bool = True, tol: float = TIE_TOL) -> list:
    """Keys whose value ties with the best one (lowest when ``lower``); NaN/None/inf never best."""
    ok = {k: v for k, v in values.items() if finite(v)}
    if not ok:
        return []
    top = min(ok.values()) if lower else max(ok.values())
    return [k for k, v in ok.items() if ties(v, top, tol)]


def smallest(values: dict, key, tol: float = TIE_TOL) -> str:
    """'yes' (``key`` alone is smallest beyond the tolerance), 'tie' (within it of the smallest),
    'no' (beaten), or 'inconclusive' when nothing is finite. A value of +inf (censored: above the
    horizon) loses to every finite one."""
    if not any(finite(v) for v in values.values()):
        return "inconclusive"
    b = best(values, True, tol)
    return "no" if key not in b else ("yes" if len(b) == 1 else "tie")


def combine(vs: list[str]) -> str:
    """One verdict from several (joints, measures, thresholds, opponents).

    yes: all yes; tie: all yes or tie, some tie; partly: some yes (or partly) and some no;
    inconclusive: none no and some inconclusive; no: the rest (all no, or no with ties: a tie
    somewhere and a loss elsewhere is not "partly" true)."""
    if not vs or all(v == "inconclusive" for v in vs):
        return "inconclusive"
    if all(v == "yes" for v in vs):
        return "yes"
    if all(v in ("yes", "tie") for v in vs):
        return "tie"
    if "no" in vs:
        return "partly" if any(v in ("yes", "partly") for v in vs) else "no"
    return "partly" if "partly" in vs else "inconclusive"


def claim(id: str, controller: str, robot: str, campaign: str, verdict: str, statistic: dict,
          text: str, evidence: str) -> dict:
    """The claim record (module docstring); ``verdict`` must be one of VERDICTS."""
    if verdict not in VERDICTS:
        raise ValueError(f"verdict must be one of {', '.join(VERDICTS)} (got {verdict!r})")
    return {"id": id, "controller": controller, "robot": robot, "campaign": campaign, "verdict": verdict,
            "statistic": statistic, "claim": text, "evidence": evidence}


def above(horizon: float) -> str:
    """How a quantity beyond the horizon is written: '> H'."""
    return f"> {horizon:g}"


def tol_text(x: float) -> str:
    """A threshold as '1e-3' (the settling thresholds, also the keys of statistics)."""
    m, e = f"{x:.0e}".split("e")
    return f"{m}e{int(e)}"


def fmt(v, digits: int = 4) -> str:
    """A number for the tables ('n/a' for None/NaN; strings such as '> 6' as they are)."""
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return "inf" if math.isinf(v) else f"{v:.{digits}g}"


FOOTER = (f"Verdicts (SPEC §12): 'tie' = within {TIE_TOL:.0%} (runtime.verdicts.TIE_TOL); 'partly' = holds "
          "for some joints, measures, thresholds or opponents and fails for others; 'inconclusive' = the "
          "data cannot decide (a bootstrap interval straddling the tie band, a slope between the bounds).")


def table(claims: list[dict]) -> str:
    """Markdown table of claims (claim, verdict, evidence) with the rules stated. ('|' in the
    evidence would break the table; write abs(x).)"""
    lines = ["| claim | holds here | evidence |", "|---|---|---|"]
    lines += [f"| {c['claim']} | {c['verdict']} | {c['evidence']} |" for c in claims]
    return "\n".join(lines + ["", FOOTER]) + "\n"
