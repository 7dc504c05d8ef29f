"""The issue-19 part of the report: goals against Pinocchio on CasADi and Pinocchio's C++
derivatives, and the BENCHMARKS.md section of :mod:`.peers`, :mod:`.derivatives` and
:mod:`.growth`, with one sentence per missed goal saying by how much and what the figures show."""
from __future__ import annotations

from . import growth
from .harness import measured
from .report_robots import _fmt, _ratio
from .robots import ROBOTS

GOALS = {"baked_vs_pinocchio_casadi": 0.8, "baked_vs_pinocchio": 8.0, "runtime_vs_pinocchio_casadi": 1.0,
         "dfd_vs_pinocchio": 2.0}
GROWTH_SLACK = 0.15      # an exponent within this of the bound counts as that order (lower-order terms)


def _goal_specs(r: str):
    """(key, figures kind, numerator, denominator, goal name, better, what) of robot ``r``."""
    return ((f"fd_{r}_baked_vs_pinocchio_casadi", "fd_ns", "ftsmc_baked", "pinocchio_casadi_baked",
             "baked_vs_pinocchio_casadi", "lower",
             f"{r}: baked forward / Pinocchio-on-CasADi baked aba (time ratio, fastest samples, <= 0.8)"),
            (f"fd_{r}_baked_vs_pinocchio", "fd_ns", "pinocchio_cxx", "ftsmc_baked", "baked_vs_pinocchio", "higher",
             f"{r}: Pinocchio C++ aba / baked forward (speed-up, fastest samples, >= 8)"),
            (f"fd_{r}_vs_pinocchio_casadi", "fd_ns", "ftsmc", "pinocchio_casadi", "runtime_vs_pinocchio_casadi",
             "lower", f"{r}: forward, parameters as inputs / Pinocchio-on-CasADi aba, symbolic inertias "
                      "(time ratio, fastest samples, <= 1)"),
            (f"dfd_{r}_vs_pinocchio", "dfd_ns", "pinocchio_cxx", "ftsmc", "dfd_vs_pinocchio", "higher",
             f"{r}: Pinocchio C++ computeABADerivatives / generated dforward, parameters as inputs "
             "(speed-up, fastest samples, >= 2)"))


def goals(res: dict, goal) -> None:
    """Adds the issue-19 goals through ``goal(key, value, target, better, what)`` of report.goals."""
    for r in ROBOTS:
        for key, kind, a, b, name, better, what in _goal_specs(r):
            figs = res.get(kind, {}).get(r, {})
            goal(key, _ratio(figs.get(a), figs.get(b)), GOALS[name], better, what)


def _ops(res: dict, r: str, kind: str) -> dict:
    return res.get("robot_ops", {}).get(r, {}).get("fd", {}) if kind == "fd_ns" else \
        res.get("dfd_ops", {}).get(r, {}).get("dfd", {})


def _why(res: dict, key: str, v: dict) -> str:
    """By how much the goal is missed, the time it would need, and the instruction counts."""
    r = key.split("_")[1]
    _, kind, a, b, _, better, what = next(s for s in _goal_specs(r) if s[0] == key)
    figs, ops = res[kind][r], _ops(res, r, kind)
    val, t = v["value"], v["target"]
    ours, theirs = (a, b) if better == "lower" else (b, a)
    need = figs[theirs]["min"] * t if better == "lower" else figs[theirs]["min"] / t
    miss = f"{val / t - 1:.0%} over the target {t:g}" if better == "lower" else f"short of {t:g} by a factor {t / val:.2f}"
    counts = f"; SX instructions {ops[ours]:,} against {ops[theirs]:,}" if ops.get(ours) and ops.get(theirs) else ""
    fold = ""
    if ours == "ftsmc_baked" and ops.get("ftsmc") and ops.get("ftsmc_baked"):
        fold = (f"; baking removes {1 - ops['ftsmc_baked'] / ops['ftsmc']:.0%} of the instructions "
                f"({ops['ftsmc']:,} -> {ops['ftsmc_baked']:,})")
    return (f"- {what.split(' (')[0]}: {val:.2f}, {miss}: {ours} takes {figs[ours]['min']:,.0f} ns, the goal needs "
            f"<= {need:,.0f} ns ({theirs}: {figs[theirs]['min']:,.0f} ns){counts}{fold}.")


def section(res: dict) -> list[str]:
    """``## 7. Dynamics for optimal control`` of BENCHMARKS.md."""
    fd, dfd, did = res.get("fd_ns", {}), res.get("dfd_ns", {}), res.get("did_ns", {})
    robots = list(ROBOTS) + [k for k in {**fd, **dfd} if k not in ROBOTS and k in dfd]   # the iiwa, --robot DIR
    L = ["## 7. Dynamics for optimal control (issue 19): baked, derivatives, Pinocchio on CasADi", "",
         "The shipped UR5 and Panda, the iiwa (pybullet's URDF, a folder made by `ftsmc new --no-tune` in the "
         "bench's temporary folder) and any `--robot DIR`. **ftsmc** is the generated `<robot>_dynamics_forward` (parameters as inputs), "
         "**ftsmc baked** `<robot>_baked_forward` (URDF parameters folded in); **Pinocchio on CasADi** is "
         "Pinocchio's `aba` instantiated on `casadi::SX` in C++ (`runtime/csrc/bench_pinocchio_casadi.cpp`, pin "
         "and casadi wheels), generated with derive-all's codegen options, with symbolic inertias and with the "
         "inertias as constants; **Pinocchio C++** its double `aba`. Friction is part of every contender. "
         "Fastest of many 2 ms samples (bold), then median and slowest, ns per call; SX instructions in brackets.",
         "", "| robot | ftsmc | ftsmc baked | Pinocchio on CasADi | Pinocchio on CasADi baked | Pinocchio C++ |",
         "|---|---:|---:|---:|---:|---:|"]
    for r in robots:
        f, ops = fd.get(r, {}), res.get("robot_ops", {}).get(r, {}).get("fd", {})
        cells = [f"{_fmt(f.get(k))}" + (f" [{ops[k]:,}]" if ops.get(k) else "")
                 for k in ("ftsmc", "ftsmc_baked", "pinocchio_casadi", "pinocchio_casadi_baked", "pinocchio_cxx")]
        L.append(f"| {r} | " + " | ".join(cells) + " |")
    L += ["", "Derivatives: `dfd` = q'' and dq''/d(q, q', tau) (`<robot>_dynamics_dforward`, `_baked_dforward`; "
          "Pinocchio's `computeABADerivatives`), `did` = dtau/d(q, q', a) (`_dinverse`; `computeRNEADerivatives`), "
          "at the URDF's parameters, every contender checked against the others before timing. **CasADi jacobian**: "
          "the naive route, CasADi's `jacobian` of the generated forward function itself (of "
          "`<robot>_dynamics_forward`, baked: of `<robot>_baked_forward`), same codegen options.", "",
          "| robot | derivatives | ftsmc | ftsmc baked | Pinocchio on CasADi | Pinocchio on CasADi baked | Pinocchio C++ "
          "| CasADi jacobian | CasADi jacobian baked |",
          "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in robots:
        for kind, figs in (("dfd", dfd.get(r, {})), ("did", did.get(r, {}))):
            ops = res.get("dfd_ops", {}).get(r, {}).get(kind, {})
            cells = [("–" if kind == "did" and k.startswith("casadi_jacobian") else f"{_fmt(figs.get(k))}")
                     + (f" [{ops[k]:,}]" if ops.get(k) else "")
                     for k in ("ftsmc", "ftsmc_baked", "pinocchio_casadi", "pinocchio_casadi_baked", "pinocchio_cxx",
                               "casadi_jacobian", "casadi_jacobian_baked")]
            L.append(f"| {r} | {kind} | " + " | ".join(cells) + " |")
    L += ["", *_growth(res.get("growth", {}))]
    g = res.get("goals", {})
    keys = {s[0] for r in ROBOTS for s in _goal_specs(r)}
    missed = [_why(res, k, v) for k, v in g.items() if k in keys and v["met"] is False]
    if missed:
        L += ["Goals missed (from this run):", "", *missed, ""]
    return L


def _growth(gr: dict) -> list[str]:
    if "counts" not in gr:
        return [f"Growth with n: {gr.get('not_measured', 'not measured')}.", ""]
    c, ns = gr["counts"], gr["n"]
    labels = (("crba", "composite-rigid-body N + LDLᵀ"), ("aba", "articulated-body recursion"),
              ("ftsmc", "**generated** (the form with fewer instructions)"),
              ("pinocchio_casadi", "Pinocchio `aba` on CasADi"), ("crba_baked", "composite-rigid-body, baked"),
              ("aba_baked", "articulated-body, baked"), ("ftsmc_baked", "**generated, baked**"),
              ("pinocchio_casadi_baked", "Pinocchio `aba` on CasADi, baked"),
              ("dforward", "**derivatives** q'', dq''/d(q, q', τ) (generated `dforward`)"),
              ("dforward_baked", "**derivatives, baked** (generated `baked_dforward`)"))
    fit = gr.get("fit", {})
    L = ["Growth with the number of joints: SX instructions of the forward dynamics and of its derivatives "
         "on random chains (`runtime/bench/growth.py`: rotated origins, axes along x/y/z, every fourth joint "
         "prismatic); growth exponent: the slope of log(count) over log(n) between the two largest chains; "
         f"fitted: the least-squares slope over every chain of n ≥ {growth.FIT_FROM}.", "",
         "| form | " + " | ".join(f"n = {n}" for n in ns) + " | growth exponent | fitted exponent |",
         "|---|" + "---:|" * (len(ns) + 2)]
    for key, label in labels:
        if key in c:
            e, f = gr["exponent"].get(key), fit.get(key)
            L.append(f"| {label} | " + " | ".join("–" if x is None else f"{x:,}" for x in c[key]) +
                     f" | {'' if e is None else f'{e:.2f}'} | {'' if f is None else f'{f:.2f}'} |")
    if "pinocchio_casadi" in gr and not measured(gr["pinocchio_casadi"]):
        L.append(f"\nPinocchio on CasADi: {gr['pinocchio_casadi']['not_measured']}.")
    L += _growth_verdict(gr)
    return L + [""]


def _growth_verdict(gr: dict) -> list[str]:
    """Issue 26 item 4: the forward form O(n), the derivatives O(n^2) at most, judged by the slope
    between the two largest chains (the asymptotic one; the fit over n >= 4 mixes in the small
    chains, where the composite-rigid-body form is the cheaper one)."""
    ex, ns = gr.get("exponent", {}), gr.get("n", [])
    out = []
    for key, what, bound in (("ftsmc_baked", "the generated forward dynamics (baked)", 1),
                             ("dforward_baked", "its derivatives (baked)", 2)):
        e = ex.get(key)
        if e is None or len(ns) < 2:
            continue
        held = e <= bound + GROWTH_SLACK
        out.append(f"- {what}: exponent {e:.2f} between n = {ns[-2]} and {ns[-1]} (fitted over n ≥ {growth.FIT_FROM}: "
                   f"{gr.get('fit', {}).get(key, float('nan')):.2f}), "
                   + (f"O(n^{bound}) (within {GROWTH_SLACK:g} of {bound})" if held else
                      f"**above O(n^{bound})** by {e - bound:.2f} in the exponent"))
    if ex.get("dforward_baked", 0) > 2 + GROWTH_SLACK:
        out.append("- Why the derivatives grow faster than n²: dq''/d(q, q') = −N⁻¹ ∂RNEA/∂(q, q') is a dense "
                   "n × 2n product with N⁻¹ applied column by column to an LDLᵀ factor (n³ work for n columns), "
                   "on top of the n² entries of ∂RNEA.")
    if ns and ns[-1] < 12:
        out.append(f"- Only chains up to n = {ns[-1]} (`--quick`): the exponents are not the asymptotic ones.")
    return ["", "Issue 26, item 4 (from these counts):", "", *out] if out else []
