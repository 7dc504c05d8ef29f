"""``settling-time``: the settling-time bound calculator of SPEC §4 on the command line.

    settling-time lemma1 --alpha A --beta B --p P --k K --gamma G
    settling-time lemma2 --alpha A --beta B --p P --k K --gamma G --theta TH --mu MU
    settling-time design [--scenario FILE] [--set KEY=VALUE ...] [--rho-min R]
                         [--observer-bound T] [--theta TH --mu MU] [--target-T T]

Each prints a table (classical bound, least bound, their ratio); ``--json`` prints one JSON object
instead, ``--latex`` the symbolic expressions. Bad input: one line on stderr, exit code 2.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

from . import bounds as B

PROG = "settling-time"


class _UsageError(Exception):
    """Raised instead of argparse's usage-and-exit, so that every error is one line."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # noqa: D102 - argparse hook
        raise _UsageError(message)


def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number (got {text!r})") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite (got {text!r})")
    return v


def _parser() -> _Parser:
    common = _Parser(add_help=False)
    out = common.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print one JSON object")
    out.add_argument("--latex", action="store_true", help="print the symbolic expressions (LaTeX)")

    lemma = _Parser(add_help=False)
    for name, what in (("alpha", "alpha > 0"), ("beta", "beta > 0"), ("p", "p > 0, p*gamma < 1"),
                       ("k", "k > 0, k*gamma > 1")):
        lemma.add_argument(f"--{name}", type=_finite, required=True, help=what)
    lemma.add_argument("--gamma", type=_finite, default=1.0, help="gamma > 0 (default 1)")

    parser = _Parser(prog=PROG, description="Settling-time bounds of SPEC §4 (Lemmas 1-3, Theorem 3).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="{lemma1,lemma2,design}")
    sub.add_parser("lemma1", parents=[lemma, common],
                   help="V' <= -(alpha V^p + beta V^k)^gamma: T1 and the least bound T*")
    l2 = sub.add_parser("lemma2", parents=[lemma, common],
                        help="V' <= -(alpha V^p + beta V^k)^gamma + theta: T2, least time, residual set")
    l2.add_argument("--theta", type=_finite, required=True, help="theta > 0")
    l2.add_argument("--mu", type=_finite, required=True, help="0 < mu < 1")

    d = sub.add_parser("design", parents=[common],
                       help="stage bounds and total for a scenario's gains (default: SPEC §5)")
    d.add_argument("--robot", metavar="DIR|NAME", default=None,
                   help="a robot folder made by ftsmc new, or a shipped robot (ur5, panda): its scenario's gains")
    d.add_argument("--scenario", metavar="FILE", help="TOML scenario merged over the robot's (default: the paper's)")
    d.add_argument("--set", dest="assign", metavar="KEY=VALUE", action="append",
                   default=[], help="override one scenario field, e.g. gains.kap1=10 (repeatable)")
    d.add_argument("--rho-min", type=_finite, default=B.DEFAULT_RHO_MIN,
                   help="assumed lower bound of lam2 b |e2|^(b-1) while reaching (default 1; "
                        "the reaching bounds scale as 1/rho_min)")
    d.add_argument("--observer-bound", type=_finite, metavar="T",
                   help="observer settling-time bound in s, added to the total (default: not defined)")
    d.add_argument("--theta", type=_finite,
                   help="observer residual: reaching by Lemma 2 with this theta (needs --mu)")
    d.add_argument("--mu", type=_finite, help="0 < mu < 1, with --theta")
    d.add_argument("--observed", type=int, default=0, metavar="N",
                   help="also simulate the proposed closed loop (C) from the scenario's cases and N random "
                        "initial errors, and report the worst settling time seen")
    d.add_argument("--target-T", type=_finite, metavar="T",
                   help="propose the smallest scaling of (kap1, kap2), and of lam1, meeting T")
    return parser


# --------------------------------------------------------------------------- output


def _fmt(x) -> str:
    return "not defined" if x is None else f"{x:.6g}"


def _ratio(least, classical) -> str:
    return "-" if least is None or classical is None or classical == 0 else f"{least / classical:.6g}"


def _table(rows) -> str:
    head = ("", "classical [s]", "least [s]", "least/classical")
    body = [(name, _fmt(c), _fmt(lst), _ratio(lst, c)) for name, c, lst in rows]
    widths = [max(len(r[i]) for r in [head, *body]) for i in range(4)]
    lines = ["  ".join(cell.ljust(w) if i == 0 else cell.rjust(w) for i, (cell, w) in
                       enumerate(zip(r, widths))) for r in [head, *body]]
    return "\n".join("  " + line for line in lines)


def _lemma_params(b) -> str:
    return f"alpha = {b.alpha:g}, beta = {b.beta:g}, p = {b.p:g}, k = {b.k:g}, gamma = {b.gamma:g}"


def _run_lemma1(args) -> str:
    b = B.lemma1(args.alpha, args.beta, args.p, args.k, args.gamma)
    if args.json:
        return json.dumps({"T_classical": b.T_classical, "T_least": b.T_least})
    if args.latex:
        return (B.latex(B.lemma1_expressions())
                + f"\n% values: T_1 = {b.T_classical:.10g}, T^* = {b.T_least:.10g}")
    return "\n".join([
        "Lemma 1: V' <= -(alpha V^p + beta V^k)^gamma",
        f"  {_lemma_params(b)}",
        "",
        _table([("settling time T", b.T_classical, b.T_least)]),
        "",
        "  classical: T1 (Lemma 1); least: T* (Gamma form, = integral of dV/(alpha V^p + beta V^k)^gamma)",
    ])


def _run_lemma2(args) -> str:
    b = B.lemma2(args.alpha, args.beta, args.p, args.k, args.gamma, args.theta, args.mu)
    if args.json:
        return json.dumps({"T_classical": b.T_classical, "T_least": b.T_least,
                           "residual_V": b.residual_V})
    if args.latex:
        return (B.latex(B.lemma2_expressions())
                + f"\n% values: T_2 = {b.T_classical:.10g}, T_2^* = {b.T_least:.10g}, "
                  f"V_res = {b.residual_V:.10g}")
    uniform = B.least_time(b.alpha, b.beta, b.p, b.k, b.gamma) / b.mu
    return "\n".join([
        "Lemma 2: V' <= -(alpha V^p + beta V^k)^gamma + theta",
        f"  {_lemma_params(b)}, theta = {b.theta:g}, mu = {b.mu:g}",
        "",
        _table([("time to the residual set", b.T_classical, b.T_least)]),
        "",
        f"  residual set: V <= {b.residual_V:.6g}",
        "  classical: T2 = T1/mu (Lemma 2); least: worst case of V' = -(alpha V^p + beta V^k)^gamma"
        " + theta to that set",
        f"  (T*/mu, the least bound through the lemma's own argument, is {uniform:.6g} s)",
    ])


def _design_json(d: B.DesignBounds, proposals) -> dict:
    reach = {"classical": d.reach.T_classical, "least": d.reach.T_least}
    if isinstance(d.reach, B.Lemma2Bound):
        reach["residual_V"] = d.reach.residual_V
    out = {
        "reach": reach,
        "slide": {"classical": d.slide.Ts_closed, "least": d.slide.Ts_exact},
        "observer": None if d.observer is None else {"classical": d.observer, "least": d.observer},
        "total": {"classical": d.total_classical, "least": d.total_least},
    }
    if proposals is not None:
        out["target"] = {"T": proposals[0].target, **{
            p.group: {"scaled": list(p.scaled), "factor": p.factor, "already_met": p.already_met,
                      "gains": None if p.after is None else {g: p.after[g] for g in p.scaled},
                      "least_total": p.total_least_after, "message": p.message}
            for p in proposals}}
    return out


def observed_worst(sc, n_random: int, seed: int = 0) -> dict:
    """Worst settling time of the proposed closed loop over the scenario's cases and ``n_random``
    seeded initial states (q(0) = qd(0) + U(-1, 1), q'(0) = qd'(0) + U(-1, 1)); simulated in C.
    Also the observer stage (SPEC §4: the worst observer settling time seen in simulation): per
    threshold x of runtime.verdicts.section4, the worst over the runs of the last time
    max_j |D_j - D_hat_j| > x (None: some run still above x at the horizon)."""
    if n_random < 0:
        raise B.BoundError(f"--observed must be >= 0 (got {n_random})")
    import numpy as np
    from ftsmc.runtime import metrics
    from ftsmc.runtime.scenario import Case
    from ftsmc.runtime.simulate import controller_gains, simulate
    from ftsmc.runtime.verdicts.section4 import OBSERVER_THRESHOLDS, last_above
    rng = np.random.default_rng(seed)
    q_ref, dq_ref = sc.reference.at0()
    cases = list(sc.cases) + [Case(tuple(q_ref + rng.uniform(-1, 1, q_ref.size)),
                                   tuple(dq_ref + rng.uniform(-1, 1, q_ref.size))) for _ in range(n_random)]
    run = sc.replace(cases=tuple(cases), log_every=1)
    gains = controller_gains(sc, "proposed")
    worst, rho_min, ratio, reach = 0.0, np.inf, 0.0, 0.0
    obs = [0.0] * len(OBSERVER_THRESHOLDS)
    for k in range(1, len(cases) + 1):
        traj = simulate(run, "proposed", k)
        m = metrics.compute(traj, sc.settle_tol, gains)
        ts = m["settling_time"]
        worst = float("inf") if None in ts else max(worst, *ts)
        rho_min = min([rho_min] + [v for v in m["min_rho"] if v is not None])
        ratio = float("inf") if None in m["reach_ratio"] else max(ratio, *m["reach_ratio"])
        reach = float("inf") if None in m["reach_time"] else max(reach, *m["reach_time"])
        err = np.abs(traj.D - traj.D_hat).max(1)
        for i, x in enumerate(OBSERVER_THRESHOLDS):
            t_obs = last_above(traj.t, err, x)
            obs[i] = float("inf") if t_obs is None else max(obs[i], t_obs)
    return {"worst": worst if np.isfinite(worst) else None, "runs": len(cases),
            "min_rho": float(rho_min) if np.isfinite(rho_min) else None,
            "reach_time_worst": reach if np.isfinite(reach) else None,
            "reach_ratio_worst": ratio if np.isfinite(ratio) else None,
            "observer_worst": {"thresholds": list(OBSERVER_THRESHOLDS),
                               "times": [v if np.isfinite(v) else None for v in obs]}}


def with_observer(d: B.DesignBounds, observed: dict) -> list[float | None]:
    """The least total with the observer stage at its observed worst settling time, per threshold
    (T_obs(x) + T_reach* + Ts*; Theorem 3 with a simulated T_obs, not a bound)."""
    rest = d.reach.T_least + d.slide.Ts_exact
    return [None if t is None else t + rest for t in observed["observer_worst"]["times"]]


def _assumption(d: B.DesignBounds, gains: dict, observed: dict | None) -> dict:
    """What the reach bound rests on (SPEC §10) and, from runs, whether they met it."""
    r = d.reaching.rho_min
    e2 = (r / (gains["lam2"] * gains["b"])) ** (1 / (gains["b"] - 1))
    rp = d.reaching
    t_star = B.reaching_bound(rp.kap1, rp.kap2, rp.nu1, rp.nu2, rp.n, 1.0)[1].T_least
    out = {"rho_min": r, "needs_abs_e2_at_least": e2, "T_star_rescaled": t_star,
           "observed_min_rho": None, "met": None,
           "rescaled_reach_ratio_worst": None, "rescaled_check": None}
    if observed is not None:
        out["observed_min_rho"] = observed["min_rho"]
        out["met"] = observed["min_rho"] is not None and observed["min_rho"] >= r
        out["rescaled_reach_ratio_worst"] = observed["reach_ratio_worst"]
        out["rescaled_check"] = observed["reach_ratio_worst"] is not None and observed["reach_ratio_worst"] <= 1.0
    return out


def _run_design(args) -> str:
    sc = B.load_scenario(args.scenario, args.assign or [], args.robot)
    gains, n = B.scenario_gains(sc)
    d = B.design(gains, n, args.rho_min, args.observer_bound, args.theta, args.mu)
    observed = observed_worst(sc, args.observed) if args.observed else None
    proposals = None
    if args.target_T is not None:
        proposals = B.propose_scaling(gains, n, args.target_T, args.rho_min, args.observer_bound,
                                      args.theta, args.mu)
    assumption = _assumption(d, gains, observed)
    if args.json:
        out = _design_json(d, proposals)
        out["assumption"] = assumption
        if observed is not None:
            out["observed"] = {**observed, "total_least_with_observer": with_observer(d, observed)}
        return json.dumps(out)
    r, s = d.reaching, d.slide
    values = (f"T_reach = {d.reach.T_classical:.10g} (least {d.reach.T_least:.10g}), "
              f"T_s = {s.Ts_closed:.10g}, T_s^* = {s.Ts_exact:.10g}, "
              f"T = {d.total_classical:.10g} (least {d.total_least:.10g})")
    if args.latex:
        parts = [B.latex(B.reaching_expressions()), B.latex(B.sliding_expressions()),
                 B.latex(B.total_expression()), f"% values: {values}"]
        if proposals:
            parts += [f"% target: {p.message}" for p in proposals]
        return "\n".join(parts)
    lemma = "Lemma 2" if isinstance(d.reach, B.Lemma2Bound) else "Lemma 1"
    lines = [
        f"Settling-time bounds, scenario {sc.name!r} of {sc.robot.name} (n = {n} joints)",
        f"  reaching: kap1 = {r.kap1:g}, kap2 = {r.kap2:g}, nu1 = {r.nu1:g}, nu2 = {r.nu2:g}, "
        f"rho_min = {r.rho_min:g} (assumed lower bound of lam2 b |e2|^(b-1); reach bounds scale as 1/rho_min)",
        f"            -> {lemma} with alpha = {r.alpha:.6g}, beta = {r.beta:.6g}, "
        f"p = z1 = {r.p:g}, k = z2 = {r.k:g}, gamma = 1"
        + (f", theta = {d.reach.theta:g}, mu = {d.reach.mu:g}"
           if isinstance(d.reach, B.Lemma2Bound) else ""),
        f"  sliding:  lam1 = {s.lam1:g}, lam2 = {s.lam2:g}, a = {s.a:g}, b = {s.b:g}",
        "",
        _table([("observer (user)", d.observer, d.observer),
                ("reach", d.reach.T_classical, d.reach.T_least),
                ("slide", s.Ts_closed, s.Ts_exact),
                ("total", d.total_classical, d.total_least)]),
        "",
        f"  reach: classical {'T2' if lemma == 'Lemma 2' else 'T1'}, least "
        f"{'time to the residual set' if lemma == 'Lemma 2' else 'T*'}; "
        "slide: classical closed form, least the exact worst case Ts*",
    ]
    if isinstance(d.reach, B.Lemma2Bound):
        lines.append(f"  reaching ends in the residual set V = s's/2 <= {d.reach.residual_V:.6g}, not at s = 0;"
                     " the slide bound is that of exact sliding (s = 0)")
    if d.observer is None:
        lines.append("  observer: not defined (no --observer-bound); the totals exclude it"
                     + (" (with --observed: see the observer stage below)" if observed is None else
                        "; its observed stage is below"))
    a = assumption
    lines += ["", f"  assumption of the reach bound: rho = lam2 b |e2|^(b-1) >= rho_min = {a['rho_min']:g} while "
                  f"reaching, i.e. |e2| >= {a['needs_abs_e2_at_least']:.3g} rad/s on every joint; rho is 0 where "
                  "e2 = 0, so it holds in rescaled time only:",
              f"  reaching ends before int_0^t rho dt reaches T* (rho_min = 1) = "
              f"{a['T_star_rescaled']:.4g} s (SPEC §10)"]
    if observed is not None:
        w = "did not settle in some run" if observed["worst"] is None else f"{observed['worst']:.4g} s"
        mr = "n/a" if a["observed_min_rho"] is None else f"{a['observed_min_rho']:.3g}"
        rr = a["rescaled_reach_ratio_worst"]
        lines += ["", f"Observed (proposed closed loop, {observed['runs']} initial states): worst settling time {w}",
                  f"  min rho while reaching {mr}: the assumption rho >= {a['rho_min']:g} is "
                  + ("met; the time bound applies" if a["met"] else "violated; the time bounds above do not apply "
                     f"(least total {d.total_least:.4g} s is not a guarantee for these runs)"),
                  "  rescaled-time reach check: worst int rho dt to |s| < 1e-3 is "
                  + ("n/a (some joint never reached)" if rr is None else
                     f"{rr:.3g} x T* -> {'holds' if rr <= 1 else 'VIOLATED'}")]
        ow, tot = observed["observer_worst"], with_observer(d, observed)
        lines += ["  observer stage (SPEC §4: worst last time max abs(D - D_hat) > x over the runs) and the least "
                  "total with it (T_obs + reach + slide, least):"]
        lines += [f"    x = {x:g} rad/s^2: T_obs " + ("not reached by the horizon" if t is None else f"{t:.4g} s")
                  + ("" if T is None else f", total {T:.4g} s") for x, t, T in zip(ow["thresholds"], ow["times"], tot)]
    if proposals:
        lines += ["", f"Target: least total < {args.target_T:g} s (now {d.total_least:.6g} s)"]
        for p in proposals:
            line = f"  {p.group}: {p.message}"
            if p.total_least_after is not None:
                line += f"; least total -> {p.total_least_after:.6g} s"
            lines.append(line)
        lines.append("  (the least total equals T at the factor; any larger factor gives less)")
    return "\n".join(lines)


def main(argv=None) -> int:
    """Entry point of the ``settling-time`` console script; returns 0, or exits 2 on bad input."""
    from ftsmc.runtime.errors import expected, one_line
    try:
        args = _parser().parse_args(argv)
        run = {"lemma1": _run_lemma1, "lemma2": _run_lemma2, "design": _run_design}[args.command]
        text = run(args)
    except (_UsageError, *expected()) as exc:
        message = one_line(exc)
        print(f"{PROG}: error: {message}", file=sys.stderr)
        sys.exit(2)
    print(text)
    return 0


if __name__ == "__main__":
    main()
