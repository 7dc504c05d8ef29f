"""The paper's Section IV claims (SPEC §6) on the runs of ``ftsmc compare`` (every controller from
every initial-state case), judged by the rules of SPEC §12.

What the claims need beyond metrics.json is each run's *evidence* (:func:`run_evidence`, from the
full-rate trajectory) and the scenario's horizon, sampling step and settling threshold; compare
writes them to evidence.json (:func:`evidence`), so that :func:`claims` recomputes the verdicts
from the committed metrics.json and evidence.json alone.
"""
from __future__ import annotations

import math

import numpy as np

from . import dominance, paired
from .rules import above, best, claim, combine, fmt, smallest, tol_text

OBSERVERS = ("proposed", "ftdo", "sto", "ndo")
SIGN_LAWS = ("nftsmc", "ftntsmc")
OBSERVER_THRESHOLDS = (0.05, 0.1, 0.2, 0.5, 1.0)
"""|D - D_hat| (rad/s²) below which an observer counts as converged: the speed verdict is given
at each (SPEC §12: a verdict that depends on a threshold is reported over a range)."""
RMS_FROM = 2.0            # s: observer RMS error from here on (after every observer's transient)


def last_above(t: np.ndarray, err: np.ndarray, x: float) -> float | None:
    """Last time err > x (0 if never; None if still above x at the end: censored)."""
    above_x = np.nonzero(err > x)[0]
    if not above_x.size:
        return 0.0
    return None if above_x[-1] == len(t) - 1 else float(t[above_x[-1]])


def run_evidence(traj) -> dict:
    """What the verdicts need from one run's trajectory: the steady error max |e1| over the last
    half per joint, the observer's convergence time at each threshold (worst joint), its RMS error
    after RMS_FROM per joint, and the size of the initial error |e1(0)|."""
    t, e1 = traj.t, traj.e1
    err = traj.D - traj.D_hat
    worst = np.abs(err).max(1)
    late = t > RMS_FROM
    return {"steady_error": np.abs(e1[t >= t[-1] / 2]).max(0).tolist(),
            "observer_time": [last_above(t, worst, x) for x in OBSERVER_THRESHOLDS],
            "observer_rms_after_2s": (np.sqrt(np.mean(err[late] ** 2, axis=0)) if late.any()
                                      else np.full(err.shape[1], np.nan)).tolist(),
            "initial_error": float(np.linalg.norm(e1[0]))}


def evidence(runs: dict, scen, case: int) -> dict:
    """evidence.json: the scenario's model, horizon, h, settle_tol, the case of Table II, the
    observer thresholds and {controller: {case: run_evidence}} (``runs``)."""
    return {"robot": scen.model, "horizon": float(scen.horizon), "h": float(scen.h),
            "settle_tol": float(scen.settle_tol), "case": int(case),
            "thresholds": list(OBSERVER_THRESHOLDS),
            "runs": {c: {str(k): e for k, e in pc.items()} for c, pc in runs.items()}}


def _worst(values) -> float:
    return math.nan if any(v is None for v in values) else max(values)


def _cases(d: dict) -> dict:
    return {int(k): v for k, v in d.items()}


def _time(v, horizon):
    """A settling/convergence time for the statistic: float, or '> H' when censored."""
    return above(horizon) if v is None or not math.isfinite(v) else v


def claims(table: dict, ev: dict, tau_max=None) -> list[dict]:
    """Claims of SPEC §6 for ``table`` ({controller: {case: metrics.compute}}) and ``ev``
    (:func:`evidence`); the index claims (IAE, ITAE, ISV) use the case of Table II and say so, every
    other maximum is over all cases. ``tau_max``: the joints' torque limits (None or all infinite:
    none), by which peak torques are shared when they differ (:func:`torque_measure`)."""
    robot, horizon, h, settle_tol, case = ev["robot"], ev["horizon"], ev["h"], ev["settle_tol"], ev["case"]
    table = {c: _cases(pc) for c, pc in table.items()}
    runs = {c: _cases(pc) for c, pc in ev["runs"].items()}
    ids = list(table)
    others = [c for c in ids if c != "proposed"]
    cases = sorted(table["proposed"])
    mk = lambda id_, v, stat, text, words: claim(id_, "proposed", robot, "compare", v, stat, text, words)  # noqa: E731
    out = [mk("fastest_settling", *_fastest(table, ids, cases, horizon, h, settle_tol))]
    out.append(mk("fixed_time", *_fixed_time(table, runs, cases, horizon)))
    out.append(mk("pareto", *_pareto(table, ids, cases, horizon, tau_max)))
    out.append(mk("tracking_accuracy", *_steady(runs, ids, cases)))
    first = {c: table[c][case] for c in ids}
    n = len(first["proposed"]["IAE"])
    for key in ("IAE", "ITAE", "ISV"):
        by_joint = [{c: first[c][key][j] for c in ids} for j in range(n)]
        verdicts = [smallest(d, "proposed") for d in by_joint]
        out.append(mk(key.lower(), combine(verdicts), {"case": case, "per_joint": by_joint, "per_joint_verdict": verdicts},
                      f"smallest {key} (case {case})",
                      "; ".join(f"joint {j + 1}: best {', '.join(best(d))} (proposed {fmt(d['proposed'])}, "
                                f"min {fmt(min(d.values()))})" for j, d in enumerate(by_joint))))
    obs = [c for c in OBSERVERS if c in ids]
    out.append(mk("observer_accuracy", *_observer_accuracy(table, runs, obs, cases, n)))
    out.append(mk("observer_speed", *_observer_speed(runs, obs, cases, ev["thresholds"], horizon)))
    out.append(mk("chattering", *_chattering(table, ids, cases)))
    return out


def _fastest(table, ids, cases, horizon, h, settle_tol):
    stat, words, per_threshold = {}, [], []
    for key, tol in (("settling_time", settle_tol), ("settling_time_1e-2", 1e-2)):
        T = {c: [_worst(table[c][k][key]) for k in cases] for c in ids}
        v, against = paired.versus(T, horizon, h)
        per_threshold.append(v)
        stat[tol_text(tol)] = {"verdict": v, "against": against,
                            "worst": {c: _time(max(T[c]) if not any(map(math.isnan, T[c])) else math.nan, horizon)
                                      for c in ids}}
        words.append(f"at {tol_text(tol)} rad {v}: " + ", ".join(f"{c} {paired.text(r)}" for c, r in against.items()))
    w = stat[tol_text(settle_tol)]["worst"]
    return (combine(per_threshold), {"cases": len(cases), "thresholds": stat},
            f"settles faster than every other law ({paired.method_text(len(cases), len(ids) - 1)})",
            "; ".join(words) + ". Worst settling time (s): " + ", ".join(f"{c} {fmt(v)}" for c, v in w.items()))


def _fixed_time(table, runs, cases, horizon):
    T = [_worst(table["proposed"][k]["settling_time"]) for k in cases]
    c = [runs["proposed"][k]["initial_error"] for k in cases]
    stat = {"settling_worst": [_time(v, horizon) for v in T], "initial_error": c,
            "reason": "the cases' initial errors span less than two decades; SPEC §12 judges fixed time on a "
                      "scaling campaign without torque limits"}
    return ("inconclusive", stat, "settling time levels off as the initial error grows (fixed time)",
            f"{len(cases)} initial errors of {min(c):.3g}-{max(c):.3g} rad "
            f"({math.log10(max(c) / min(c)):.2g} decades): too narrow; proposed "
            f"{fmt(min(T))}-{fmt(max(T))} s")


def torque_measure(tau_max) -> tuple[object, str, bool]:
    """(peak |tau_i| per joint -> one number, its words, whether it is a share): the largest share of each joint's limit
    when the limits differ (the measure tuning uses), else the largest peak in N m."""
    lim = [float(v) for v in tau_max] if tau_max is not None else []
    if lim and all(math.isfinite(v) for v in lim) and len(set(lim)) > 1:
        return (lambda peaks: max(p / t for p, t in zip(peaks, lim)),
                "peak torque = max over joints and cases of peak abs(tau_i) / tau_max,i (the joints' limits differ: "
                + "/".join(f"{v:g}" for v in lim) + " N m)", True)
    return max, "peak torque = max over joints and cases of peak abs(tau), N m" + (
        " (every joint's limit is the same)" if lim and all(math.isfinite(v) for v in lim) else " (no torque limits)"), False


def _pareto(table, ids, cases, horizon, tau_max=None):
    measure, words, share = torque_measure(tau_max)
    pts = {}
    for c in ids:
        st = [_worst(table[c][k]["settling_time"]) for k in cases]
        tau = max(measure(table[c][k]["peak_tau"]) for k in cases)
        pts[c] = (tau, math.inf if any(map(math.isnan, st)) else max(st))
    hits = dominance.beaten([pts["proposed"]], {c: [p] for c, p in pts.items() if c != "proposed"})
    stat = {"objectives": ["peak_tau_share" if share else "peak_tau", "settling_worst"], "measure": words,
            "points": {c: [p[0], _time(p[1], horizon)] for c, p in pts.items()},
            "dominated_by": [{**d, "point": [d["point"][0], _time(d["point"][1], horizon)]} for d in hits]}
    tau_text = (lambda v: f"{100 * v:.1f} %") if share else fmt           # noqa: E731
    return ("no" if hits else "yes", stat,
            "no other law settles faster (worst case) at no more peak torque",
            f"{words}; peak torque / worst settling s: "
            + ", ".join(f"{c} {tau_text(p[0])} / {fmt(_time(p[1], horizon))}" for c, p in pts.items())
            + "; proposed dominated by " + (", ".join(d["law"] for d in hits) or "none"))


def _steady(runs, ids, cases):
    n = len(runs["proposed"][cases[0]]["steady_error"])
    by_joint = [{c: max(runs[c][k]["steady_error"][j] for k in cases) for c in ids} for j in range(n)]
    verdicts = [smallest(d, "proposed") for d in by_joint]
    return (combine(verdicts), {"per_joint": by_joint, "per_joint_verdict": verdicts},
            "higher tracking accuracy: smallest steady error (max abs(e1) over the last half, worst case)",
            "; ".join(f"joint {j + 1}: proposed {fmt(d['proposed'], 3)}, best {', '.join(best(d))} "
                      f"{fmt(min(d.values()), 3)} rad" for j, d in enumerate(by_joint)))


def _observer_accuracy(table, runs, obs, cases, n):
    acc = {c: max(_worst(table[c][k]["observer_error"]) for k in cases) for c in obs}
    rms = {c: [max(runs[c][k]["observer_rms_after_2s"][j] for k in cases) for j in range(n)] for c in obs}
    rms_joint = [{c: rms[c][j] for c in obs} for j in range(n)]
    parts = [smallest(acc, "proposed")] + [smallest(d, "proposed") for d in rms_joint]
    return (combine(parts), {"cases": cases, "max_error_after_settling": acc, "rms_after_2s": rms, "verdicts": parts},
            "the AFTDO estimates D more accurately than the other observers",
            f"max abs(D - D_hat) after settling, worst of the {len(cases)} cases (rad/s²): "
            + ", ".join(f"{c} {fmt(acc[c])}" for c in obs)
            + "; RMS after 2 s per joint, worst case: " + ", ".join(f"{c} {'/'.join(fmt(v) for v in rms[c])}" for c in obs))


def _observer_speed(runs, obs, cases, thresholds, horizon):
    times = {c: [max(math.inf if runs[c][k]["observer_time"][i] is None else runs[c][k]["observer_time"][i]
                     for k in cases) for i in range(len(thresholds))] for c in obs}
    verdicts = [smallest({c: times[c][i] for c in obs}, "proposed") for i in range(len(thresholds))]
    return (combine(verdicts), {"thresholds": thresholds, "verdicts": verdicts,
                                "times": {c: [_time(v, horizon) for v in ts] for c, ts in times.items()}},
            "the AFTDO estimates D faster than the other observers (over a range of thresholds)",
            f"last time abs(D - D_hat) > x on any joint, worst of {len(cases)} cases (s): "
            + "; ".join(f"x = {x:g} rad/s² {v}: " + ", ".join(f"{c} {fmt(_time(times[c][i], horizon), 3)}" for c in obs)
                        for i, (x, v) in enumerate(zip(thresholds, verdicts))))


def _chattering(table, ids, cases):
    ch = {c: [max(table[c][k]["chattering"]) for k in cases] for c in ids}
    hp = {c: [max(table[c][k]["chattering_hp"]) for k in cases] for c in ids}
    signs = [c for c in SIGN_LAWS if c in ids]
    ok = bool(signs) and all(max(ch["proposed"]) * 100 < min(ch[c]) and max(hp["proposed"]) * 100 < min(hp[c])
                             for c in signs)
    return ("yes" if ok else "no", {"cases": cases, "total_variation": ch, "high_pass_rms": hp, "factor": 100},
            "its torque does not chatter while nftsmc and ftntsmc do (both measures 100 times smaller)",
            f"TV index / high-pass RMS, proposed's worst and the sign laws' least of the {len(cases)} cases: "
            + ", ".join(f"{c} {fmt(max(ch[c]) if c == 'proposed' else min(ch[c]))} N m/s / "
                        f"{fmt(max(hp[c]) if c == 'proposed' else min(hp[c]))} N m" for c in ["proposed"] + signs))
