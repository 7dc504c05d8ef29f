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
    """Markdown table of (claim, verdict, evidence) rows, with the tolerance stated. ('|' in the
    evidence would break the table; write abs(x).)"""
    lines = ["| claim | holds here | evidence |", "|---|---|---|"]
    lines += [f"| {c} | {v} | {e} |" for c, v, e in claims]
    lines.append("")
    lines.append(f"Verdicts: 'tie' = within {TIE_TOL:.0%} of the best (runtime.verdicts.TIE_TOL); "
                 "'partly' = holds for some joints or measures, not all.")
    return "\n".join(lines) + "\n"


def yes_no(ok: bool) -> str:
    return "yes" if ok else "no"


def _worst(values) -> float:
    return math.inf if None in values else max(values)


def _obs_time(traj, eps: float = 0.5) -> float:
    """Last time |D - D_hat| > eps on any joint (0 if never)."""
    import numpy as np
    err = np.abs(traj.D - traj.D_hat)
    above = np.nonzero((err > eps).any(1))[0]
    return float(traj.t[above[-1]]) if above.size else 0.0


def combine(vs: list[str]) -> str:
    """One verdict from several (joints, measures): yes if all yes, tie if all yes/tie, partly if
    any holds, else no."""
    if all(x == "yes" for x in vs):
        return "yes"
    if all(x in ("yes", "tie") for x in vs):
        return "tie"
    return "partly" if any(x in ("yes", "tie", "partly") for x in vs) else "no"


def _per_joint(values_by_joint: list[dict], key: str) -> str:
    return combine([smallest(d, key) for d in values_by_joint])


def section4(table: dict, trajs: dict, case: int = 1,
             observers=("proposed", "ftdo", "sto", "ndo")) -> list[tuple[str, str, str]]:
    """The paper's Section IV claims (SPEC §6) on the comparison runs.

    ``table``: {controller: {case: metrics.compute(...)}}; ``trajs``: {controller: Trajectory of
    ``case``}, the case whose metrics the single-run claims use. Returns (claim, verdict, evidence)
    rows; verdicts yes / tie / partly / no."""
    import numpy as np
    ids = list(table)
    others = [c for c in ids if c != "proposed"]
    fmt = lambda v: "n/a" if v is None or not math.isfinite(v) else f"{v:.4g}"   # noqa: E731
    per_case = {c: [_worst(m["settling_time"]) for m in table[c].values()] for c in ids}
    w = {c: max(v) for c, v in per_case.items()}
    slow = [c for c in others if w[c] > 2.0]
    v1 = "yes" if w["proposed"] <= 1.35 and len(slow) == len(others) else ("partly" if slow and w["proposed"] <= 1.35
                                                                           else "no")
    claims = [("tracks in about 1.2-1.3 s, the others need over 2 s", v1,
               f"proposed worst {fmt(w['proposed'])} s; over 2 s: {', '.join(slow) or 'none'} "
               f"({', '.join(f'{c} {fmt(w[c])}' for c in others)})")]
    tp = per_case["proposed"]
    spread = max(tp) - min(tp)
    claims.append(("settling time barely changes across the initial states", yes_no(spread < 0.25 * max(tp)),
                   f"proposed {fmt(min(tp))}-{fmt(max(tp))} s (spread {fmt(spread)} s)"))
    first = {c: table[c][case] for c in ids}
    ch = {c: max(first[c]["chattering"]) for c in ids}
    hp = {c: max(first[c]["chattering_hp"]) for c in ids}
    sign_laws = [c for c in ("nftsmc", "ftntsmc") if c in ids]
    ok = all(ch["proposed"] * 100 < ch[c] and hp["proposed"] * 100 < hp[c] for c in sign_laws)
    claims.append(("its torque does not chatter while nftsmc and ftntsmc do", yes_no(ok),
                   "TV index / high-pass RMS: " + ", ".join(f"{c} {fmt(ch[c])} N m/s / {fmt(hp[c])} N m"
                                                           for c in ["proposed"] + sign_laws)))
    n = len(first["proposed"]["IAE"])
    for key in ("IAE", "ITAE", "ISV"):
        by_joint = [{c: first[c][key][j] for c in ids} for j in range(n)]
        claims.append((f"smallest {key}", _per_joint(by_joint, "proposed"),
                       "; ".join(f"joint {j + 1}: best {', '.join(best(d))} (proposed {fmt(d['proposed'])}, "
                                 f"min {fmt(min(d.values()))})" for j, d in enumerate(by_joint))))
    obs = [c for c in observers if c in ids]
    acc = {c: _worst(first[c]["observer_error"]) for c in obs}
    rms = {c: np.sqrt(np.mean((trajs[c].D - trajs[c].D_hat)[trajs[c].t > 2] ** 2, axis=0)) for c in obs}
    rms_joint = [{c: float(rms[c][j]) for c in obs} for j in range(n)]
    verdict = combine([smallest(acc, "proposed"), _per_joint(rms_joint, "proposed")])
    claims.append(("the AFTDO estimates D more accurately than the other observers", verdict,
                   "max abs(D - D_hat) after settling: " + ", ".join(f"{c} {fmt(acc[c])}" for c in obs)
                   + "; RMS after 2 s per joint: " + ", ".join(f"{c} {'/'.join(fmt(v) for v in rms[c])}" for c in obs)))
    spd = {c: _obs_time(trajs[c]) for c in obs}
    claims.append(("the AFTDO estimates D faster than the other observers", smallest(spd, "proposed"),
                   "last time abs(D - D_hat) > 0.5 rad/s² (s): " + ", ".join(f"{c} {fmt(spd[c])}" for c in obs)))
    return claims
