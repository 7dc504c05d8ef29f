"""The issue-26 part of the report: the goals of its item 3 and ``## 10. The dynamics' limit``: per
generated function and robot its operations, ns per call, operations per cycle at the clock, and
``.text`` size; the instruction-cache knee (:mod:`.knee`); one sentence per missed goal saying by
how much and what the operation counts show."""
from __future__ import annotations

from .harness import measured
from .knee import KNEE_JUMP, ROBOT_POINTS
from .operations import FUNCTIONS
from .report_robots import _fmt, _ratio

ROBOTS = ("ur5", "panda", "iiwa")
GOALS = {"baked_vs_pinocchio_casadi": 0.7, "baked_vs_pinocchio": 10.0, "dfd_vs_pinocchio": 2.5,
         "dfd_vs_jacobian": 0.6, "id_vs_rnea": 0.9, "derive_7dof_s": 30.0, "knee": 1.0}
SEVEN_DOF = ("panda", "iiwa")
KNEE_ROBOT, KNEE_FUNCTION = "panda", "baked_dforward"
TIMED = {kind: (key, contender) for key, contender, kind in ROBOT_POINTS}     # function -> its figure


def _specs(r: str):
    """(key, figures, numerator, denominator, goal, better, what) of robot ``r``'s timing goals."""
    return ((f"limit_fd_{r}_baked_vs_pinocchio_casadi", "fd_ns", "ftsmc_baked", "pinocchio_casadi_baked",
             "baked_vs_pinocchio_casadi", "lower",
             f"issue 26, {r}: baked forward / Pinocchio-on-CasADi baked aba (time ratio, fastest samples, <= 0.7)"),
            (f"limit_fd_{r}_baked_vs_pinocchio", "fd_ns", "pinocchio_cxx", "ftsmc_baked", "baked_vs_pinocchio",
             "higher", f"issue 26, {r}: Pinocchio C++ aba / baked forward (speed-up, fastest samples, >= 10)"),
            (f"limit_dfd_{r}_baked_vs_pinocchio", "dfd_ns", "pinocchio_cxx", "ftsmc_baked", "dfd_vs_pinocchio",
             "higher", f"issue 26, {r}: Pinocchio C++ computeABADerivatives / baked dforward (speed-up, fastest "
                       "samples, >= 2.5)"),
            (f"limit_dfd_{r}_baked_vs_jacobian", "dfd_ns", "ftsmc_baked", "casadi_jacobian_baked", "dfd_vs_jacobian",
             "lower", f"issue 26, {r}: baked dforward / naive CasADi jacobian of the baked forward (time ratio, "
                      "fastest samples, <= 0.6)"),
            (f"limit_id_{r}_vs_rnea", "id_ns", "ftsmc", "casadi_recursive", "id_vs_rnea", "lower",
             f"issue 26, {r}: generated inverse / CasADi RNEA (time ratio, fastest samples, <= 0.9)"))


def _knee_value(res: dict) -> tuple[float | None, float | None, float | None]:
    """(.text KB of the Panda's baked dforward / the knee, its KB, the knee KB)."""
    k = res.get("knee", {})
    c = res.get("ops", {}).get(KNEE_ROBOT, {}).get(KNEE_FUNCTION, {})
    kb = c["code"]["text"] / 1024 if "text" in c.get("code", {}) else None
    knee = k.get("knee") if isinstance(k, dict) else None
    at = knee["knee"] if knee and knee["found"] else None
    return (kb / at if kb and at else None), kb, at


def goals(res: dict, goal) -> None:
    """Adds the issue-26 goals through ``goal(key, value, target, better, what)`` of report.goals."""
    for r in ROBOTS:
        for key, kind, a, b, name, better, what in _specs(r):
            figs = res.get(kind, {}).get(r, {})
            goal(key, _ratio(figs.get(a), figs.get(b)), GOALS[name], better, what)
    d = res.get("derive_s", {})
    for r in SEVEN_DOF:
        goal(f"limit_derive_{r}_s", d[r]["median"] if measured(d.get(r)) else None, GOALS["derive_7dof_s"], "lower",
             f"issue 26, derive-all --urdf {r} (7 joints) with every controller and the derivatives (s, < 30)")
    goal("limit_knee", _knee_value(res)[0], GOALS["knee"], "lower",
         f"issue 26, {KNEE_ROBOT} {KNEE_FUNCTION} .text / the instruction-cache knee of section 10 (< 1)")


def _why(res: dict, key: str, v: dict) -> str:
    """By how much a goal is missed and what the counts say."""
    val, t = v["value"], v["target"]
    if key == "limit_knee":
        _, kb, at = _knee_value(res)
        kn = res["knee"]["knee"]
        return (f"- {KNEE_ROBOT} {KNEE_FUNCTION}: {kb:,.0f} KB of .text, {val:.1f}× the knee at {at:,.0f} KB, where "
                f"the time per operation rises {kn['jump']:.2f}× ({kn['low']:.3f} -> {kn['high']:.3f} ns): the code "
                "no longer fits the instruction cache and streams from the next level on every call; below the knee "
                f"needs {1 - 1 / val:.0%} less code (fewer operations, or parts that each fit and run one after the other).")
    if key.startswith("limit_derive"):
        return f"- {v['what'].split(' (')[0].removeprefix('issue 26, ')}: {val:.1f} s, {val - t:.1f} s ({val / t - 1:.0%}) over the {t:g} s target."
    r = key.split("_")[2]
    _, kind, a, b, _, better, what = next(s for s in _specs(r) if s[0] == key)
    figs = res[kind][r]
    ops = _ops(res, r, kind)
    ours, theirs = (a, b) if better == "lower" else (b, a)
    need = figs[theirs]["min"] * t if better == "lower" else figs[theirs]["min"] / t
    miss = f"{val / t - 1:.0%} over the target {t:g}" if better == "lower" else f"short of {t:g} by a factor {t / val:.2f}"
    per = figs[ours]["min"] / ops[ours] if ops.get(ours) else None
    budget = (f"; at the {per:.3f} ns per instruction {ours} runs at here, that is <= {need / per:,.0f} of its "
              f"{ops[ours]:,} SX instructions" if per else "")
    if ops.get(ours) and ops.get(theirs):
        op_r, t_r = ops[ours] / ops[theirs], figs[ours]["min"] / figs[theirs]["min"]
        how = ("the time ratio follows the instruction ratio" if abs(t_r / op_r - 1) < 0.1 else
               f"each of ours costs {t_r / op_r:.2f}× the time of theirs (code size, operation mix: section 10)")
        counts = f"; SX instructions {ops[ours]:,} against {ops[theirs]:,} ({op_r:.2f}×): {how}"
    elif theirs == "pinocchio_cxx":
        counts = "; Pinocchio's C++ runs its generic recursion (6×6 spatial algebra in loops), no instruction count"
    else:
        counts = ""
    return (f"- {what.split(' (')[0].removeprefix('issue 26, ')}: {val:.2f}, {miss}: {ours} takes {figs[ours]['min']:,.0f} ns, the goal needs "
            f"<= {need:,.0f} ns ({theirs}: {figs[theirs]['min']:,.0f} ns){counts}{budget}.")


def _ops(res: dict, r: str, kind: str) -> dict:
    if kind in ("fd_ns", "id_ns"):
        return res.get("robot_ops", {}).get(r, {}).get(kind[:2], {})
    return res.get("dfd_ops", {}).get(r, {}).get(kind[:3], {})


def _clock(res: dict) -> float | None:
    mhz = res.get("machine", {}).get("cpu_mhz")
    return mhz / 1000 if mhz else None


def section(res: dict) -> list[str]:
    """``## 10. The dynamics' limit`` of BENCHMARKS.md."""
    ghz, ops = _clock(res), res.get("ops", {})
    clk = (f"{ghz:.2f} GHz, the `cpu MHz` of `/proc/cpuinfo` (read, not measured: a virtual machine's figure, "
           "boost not included, so operations per cycle may be overstated)" if ghz else "not known")
    L = ["## 10. The dynamics' limit (issue 26): operations, time, operations per cycle, code size", "",
         "Per generated function of the UR5, Panda and iiwa: CasADi instructions and arithmetic by kind (section 9), "
         "the fastest sample of its time per call (sections 5 and 7; `baked_inverse` is not timed there), operations "
         f"per cycle = arithmetic / (ns × clock) at {clk}, and `.text` of `gcc -O2 -c`.", "",
         "| robot | function | instructions | arithmetic | mul/add | div | sqrt | trig | ns per call | "
         "operations per cycle | ns per operation | .text KB |", "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in ROBOTS:
        funcs = ops.get(r)
        if not isinstance(funcs, dict) or "not_measured" in funcs:
            why = funcs.get("not_measured") if isinstance(funcs, dict) else res.get(r, {}).get("not_measured", "not run")
            L.append(f"| {r} | – | not measured: {why} |" + " |" * 9)
            continue
        for kind in FUNCTIONS:
            c = funcs.get(kind, {})
            if "not_measured" in c or not c:
                continue
            key, contender = TIMED.get(kind, (None, None))
            fig = res.get(key, {}).get(r, {}).get(contender) if key else None
            ns = fig["min"] if measured(fig) else None
            ipc = f"{c['arithmetic'] / (ns * ghz):.2f}" if ns and ghz else "–"
            per = "–" if ns is None else f"{ns / c['arithmetic']:.3f}"
            text = f"{c['code']['text'] / 1024:,.1f}" if "text" in c.get("code", {}) else "–"
            L.append(f"| {r} | {kind} | {c['n_instructions']:,} | {c['arithmetic']:,} | {c['muladd']:,} | {c['div']:,} | "
                     f"{c['sqrt']:,} | {c['trig']:,} | {'not timed' if ns is None else f'{ns:,.0f}'} | {ipc} | "
                     f"{per} | {text} |")
    L += ["", *_anchors(res), *_knee_section(res.get("knee", {}))]
    g = res.get("goals", {})
    keys = {s[0] for r in ROBOTS for s in _specs(r)} | {f"limit_derive_{r}_s" for r in SEVEN_DOF} | {"limit_knee"}
    missed = [_why(res, k, v) for k, v in g.items() if k in keys and v["met"] is False]
    if missed:
        L += ["Issue-26 goals missed (from this run):", "", *missed, ""]
    return L


ANCHORS = {"baked_forward": (2400, 900.0), "baked_dforward": (16500, 2500.0)}   # issue 26: operations, ns
ANCHOR_GHZ = 3.8          # Pinocchio + CppADCodeGen on the iiwa, i7-10700K (GRiDBenchmarks)


def _anchors(res: dict) -> list[str]:
    """The iiwa against the published anchors the issue quotes (operations, and time per cycle)."""
    funcs, ghz = res.get("ops", {}).get("iiwa", {}), _clock(res)
    if not isinstance(funcs, dict) or "not_measured" in funcs:
        return []
    out = []
    for kind, (ops, ns) in ANCHORS.items():
        c = funcs.get(kind, {})
        key, contender = TIMED[kind]
        fig = res.get(key, {}).get("iiwa", {}).get(contender)
        if "arithmetic" not in c:
            continue
        t = (f"; {fig['min']:,.0f} ns here ({fig['min'] * ghz:,.0f} cycles at {ghz:.2f} GHz) against the published "
             f"{ns:,.0f} ns of Pinocchio with CppADCodeGen ({ns * ANCHOR_GHZ:,.0f} cycles at {ANCHOR_GHZ:g} GHz)"
             if measured(fig) and ghz else "")
        out.append(f"- iiwa `{kind}`: {c['arithmetic']:,} arithmetic operations against the issue's count of "
                   f"~{ops:,} ({c['arithmetic'] / ops:.2f}×){t}.")
    return ["Against the published anchors (issue 26):", "", *out, ""] if out else []


def _joined(ns) -> str:
    """``[3, 5, 6]`` -> "3, 5 and 6"."""
    ns = [str(n) for n in ns]
    return ns[0] if len(ns) == 1 else ", ".join(ns[:-1]) + " and " + ns[-1]


def _knee_section(k: dict) -> list[str]:
    if "points" not in k:
        return [f"Instruction-cache knee: not measured: {k.get('not_measured', 'not run')}.", ""]
    L = ["### Instruction-cache knee", "",
         "Time per arithmetic operation against the size of the code (`runtime/bench/knee.py`): the baked forward "
         f"dynamics and derivatives of random chains (section 7's growth chains and chains of {_joined(k['extra_sizes'])} "
         "joints, up to "
         f"{k['max_instructions']:,} instructions, timed round-robin here) and the robots' functions above (their fastest samples); "
         f"the sin/cos calls are taken off at {k['sincos_ns']:.1f} ns per sin/cos pair "
         "(timed alone). " + (f"L1 instruction cache of this machine: {k['l1i_kb']:.0f} KB per core. " if k.get("l1i_kb") else ""),
         "", "| function | .text KB | instructions | arithmetic | ns per call | ns per operation (sin/cos off) |",
         "|---|---:|---:|---:|---:|---:|"]
    for p in k["points"]:
        per = "–" if p["ns_per_op"] is None else f"{p['ns_per_op']:.3f}"
        L.append(f"| {p['source']} | {p['text'] / 1024:,.1f} | {p['n_instructions']:,} | {p['arithmetic']:,} | "
                 f"{p['ns']:,.0f} | {per} |")
    kn = k.get("knee")
    if kn is None:
        L += ["", "Too few points for a knee."]
    elif kn["found"]:
        L += ["", f"**Knee at about {kn['knee']:,.0f} KB of .text** (between {kn['below']:,.1f} and {kn['above']:,.1f} KB): "
              f"{kn['low']:.3f} ns per operation below, {kn['high']:.3f} above ({kn['jump']:.2f}×; medians of the "
              "two-level fit)."]
    else:
        L += ["", f"No knee in the measured range: the best two-level split (at {kn['knee']:,.0f} KB) changes the time "
              f"per operation by {kn['jump']:.3f}×, less than the {KNEE_JUMP:g}× that counts as one."]
    return L + [""]
