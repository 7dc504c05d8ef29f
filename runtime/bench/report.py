"""The goals of ``ftsmc bench`` (each: measured value, target, met) and the BENCHMARKS.md report."""
from __future__ import annotations

import re
from pathlib import Path

from . import onboard, operations, report_limit, report_peers, report_robots
from .harness import measured, not_measured
from .robots import ROBOTS

GOALS = {"fd_n2_vs_recursive": 1.0, "fd_n6_vs_recursive": 1.2, "fd_vs_pinocchio": 10.0,
         "loop_c_vs_numpy": 200.0, "derive_default_s": 10.0, "derive_n6_s": 30.0,
         "campaign_speedup_w2": 1.8, "campaign_overhead": 0.05, "campaign_montecarlo_1000_s": 30.0,
         "new_7_joint_arm_s": onboard.GOAL_S}


def median_ratio(a, b) -> float | None:
    return a["median"] / b["median"] if measured(a) and measured(b) else None


def goals(res: dict) -> dict:
    """Each goal: the measured value, the target and met (None: not measured)."""
    fd, out = res["fd_ns"], {}

    def goal(key, value, target, better="lower", what=""):
        met = None if value is None else (value <= target if better == "lower" else value >= target)
        out[key] = {"value": value, "target": target, "met": met, "what": what}

    goal("fd_n2_vs_recursive", median_ratio(fd["n2"].get("ftsmc"), fd["n2"].get("casadi_recursive")),
         GOALS["fd_n2_vs_recursive"], what="generated / CasADi ABA, n = 2 (time ratio, <= 1)")
    goal("fd_n6_vs_recursive", median_ratio(fd["n6"].get("ftsmc"), fd["n6"].get("casadi_recursive")),
         GOALS["fd_n6_vs_recursive"], what="generated / CasADi ABA, n = 6 (time ratio, <= 1.2)")
    via = "" if str(res["notes"].get("pinocchio", "")).startswith("C++") else "; Python binding, not comparable"
    for key in ("n2", "n6"):
        goal(f"fd_{key}_vs_pinocchio", median_ratio(fd[key].get("pinocchio"), fd[key].get("ftsmc")),
             GOALS["fd_vs_pinocchio"], "higher", f"Pinocchio / generated, n = {key[1:]} (speed-up, >= 10{via})")
    loop = res["loop_s"]
    goal("loop_c_vs_numpy", median_ratio(loop.get("numpy"), loop.get("c")), GOALS["loop_c_vs_numpy"], "higher",
         "NumPy loop / C loop (speed-up, >= 200)")
    d = res["derive_s"]
    goal("derive_default_s", d["default"]["median"] if measured(d.get("default")) else None,
         GOALS["derive_default_s"], what="derive-all, default set (s, < 10)")
    goal("derive_n6_s", d["n6"]["median"] if measured(d.get("n6")) else None, GOALS["derive_n6_s"],
         what="derive-all --arm 6:dm (s, < 30)")
    report_robots.goals(res, goal)
    report_peers.goals(res, goal)
    report_limit.goals(res, goal)
    camp = res.get("campaign", {})
    ok = "runs_per_s" in camp
    goal("campaign_speedup_w2", camp["speedup_w2"] if ok else None, GOALS["campaign_speedup_w2"], "higher",
         "campaign, 2 Dask workers / 1 worker (speed-up, >= 1.8)")
    goal("campaign_overhead", camp["overhead"] if ok else None, GOALS["campaign_overhead"],
         what="campaign, 1 worker vs in-process loop (overhead, <= 0.05)")
    goal("campaign_montecarlo_1000_s", camp["montecarlo_1000_s"] if ok else None,
         GOALS["campaign_montecarlo_1000_s"], what="montecarlo, 1000 samples of one controller (s, < 30)")
    goal("new_7_joint_arm_s", onboard.goal_value(res), GOALS["new_7_joint_arm_s"],
         what="ftsmc new of a 7-joint arm, tuning included (s, < 300)")
    return out


def _fmt(fig, unit: str = "", scale: float = 1.0, digits: int = 0) -> str:
    if not measured(fig):
        reason = fig.get("not_measured", "not measured") if isinstance(fig, dict) else "not measured"
        return f"not measured: {reason}" if not reason.startswith("not measured") else reason
    f = lambda v: f"{v * scale:,.{digits}f}"
    return f"{f(fig['median'])}{unit} ({f(fig['min'])}–{f(fig['max'])})"


_FD_ROWS = (("ftsmc", "**ftsmc generated** (`derive-all`: Lagrangian N, collected B q', G, absolute-angle trig, LDLᵀ)"),
            ("casadi_recursive", "(a) recursive baseline: ABA in CasADi SX, same codegen options"),
            ("pinocchio", "(b) Pinocchio `aba`"),
            ("lambdify", "(c) SymPy `lambdify(cse=True)` N, rhs + `numpy.linalg.solve` (Python)"),
            ("numpy", "(d) hand-written NumPy (Python; n = 2: closed form of SPEC §1, n = 6: centre-of-mass Jacobians)"),
            ("ablation_generic_solve", "ablation: generated form with CasADi's generic `solve` instead of LDLᵀ"),
            ("ablation_relative_trig", "ablation: sin/cos of the angle sums q_(j+1) + … + q_k kept"),
            ("ablation_coriolis_product", "ablation: B(q, q') q' as a matrix product"),
            ("ablation_plain", "ablation: all three (the first generator: Lagrangian N, B, G + `ca.solve`)"))


def markdown(res: dict, fw_section: str | None, old_fw_section: str | None) -> str:
    m, fd, g = res["machine"], res["fd_ns"], res["goals"]
    quick = res["quick"]
    L = ["# Benchmarks", "",
         "Written by `ftsmc bench`" + (" --quick" if quick else "") + " (`runtime/bench/`); do not edit by hand, "
         "rerun it. Every figure is the median of repeated samples with the min–max in brackets; "
         "C is timed by `runtime/csrc/bench_harness.c` (`clock_gettime`, many calls per sample, `-O2`). "
         "The machine is shared (2 cores, other jobs running): compare figures within a table, "
         "which were measured in the same run." + (" **Quick run**: fewer repeats, Python loops "
                                                    "shortened and extrapolated." if quick else ""), "",
         "## Machine", "",
         "| what | value |", "|---|---|",
         f"| CPU | {m['cpu']} |", f"| cores | {m['cores']} |", f"| OS | {m['os']} |",
         f"| Python | {m['python']} |", f"| NumPy | {m['numpy']} |", f"| CasADi | {m['casadi']} |",
         f"| SymPy | {m['sympy']} |", f"| Pinocchio (pin) | {m['pinocchio'] or 'not installed'} |",
         f"| C compiler | {m['cc']} |", f"| C++ compiler | {m['cxx']} |",
         f"| clock (`cpu MHz`, /proc/cpuinfo) | {m.get('cpu_mhz') or 'not known'} |",
         f"| load average at start / end (1, 5, 15 min) | {_load(m.get('load_avg'))} / {_load(res.get('load_end'))} |",
         f"| wall time of this run | {_minutes(res.get('wall_s'))} |", ""]
    if m.get("openblas_coretype"):
        L += [f"OPENBLAS_CORETYPE={m['openblas_coretype']} was set (left as is; it can slow NumPy's LAPACK calls).", ""]

    L += ["## Goals", "", "| goal | measured | target | met |", "|---|---:|---:|---|"]
    for key, v in g.items():
        val = "not measured" if v["value"] is None else f"{v['value']:.2f}"
        met = "not measured" if v["met"] is None else ("**met**" if v["met"] else "**not met**")
        L.append(f"| {v['what']} | {val} | {v['target']:g} | {met} |")
    missed = [v["what"].split(" (")[0] for v in g.values() if v["met"] is False]
    if missed:
        L += ["", f"Not met: {'; '.join(missed)}. Sections 1 (planar arms), 5 and 7 (URDF robots) and 10 (issue 26: "
              "operations, code size, the instruction-cache knee) give the figures behind each goal; `docs/benchmarks.md` says how the generated forward dynamics was chosen "
              "and what is left."]
    L.append("")

    L += ["## 1. Forward dynamics q'' = N⁻¹(τ − Bq' − G − F), ns per call", "",
          "2-link point-mass arm (`arm2pm`, as generated in `generated/`) and a 6-link arm with "
          "distributed mass (`derive-all --arm 6:dm` into a temporary folder). Friction "
          "Fc tanh(q'/vs) + Fv q' is part of every contender (Pinocchio: subtracted from τ before "
          "`aba`). Every contender was checked against the generated C on 50 random states and "
          "parameter sets before timing (max |Δ| / max(1, |q''|) in the last column).", "",
          "| implementation | n = 2 (ns) | n = 6 (ns) | n = 6 / generated | CasADi instructions n = 2 / 6 | "
          "sin+cos calls n = 2 / 6 | check n = 2 / n = 6 |",
          "|---|---:|---:|---:|---:|---:|---:|"]
    for key, label in _FD_ROWS:
        a, b = fd["n2"].get(key, not_measured("-")), fd["n6"].get(key, not_measured("-"))
        ratio = median_ratio(b, fd["n6"].get("ftsmc"))
        chk = "/".join(f"{res['fd_check'][k].get(key):.0e}" if res["fd_check"][k].get(key) is not None else "–"
                       for k in ("n2", "n6"))
        ops = ["/".join(str(res["fd_ops"].get(k, {}).get(key, {}).get(what, "–")) for k in ("n2", "n6"))
               for what in ("instructions", "trig_calls")]
        ops = [o if o != "–/–" else "" for o in ops]
        ratio_s = "" if ratio is None else f"{ratio:.2f}"
        L.append(f"| {label} | {_fmt(a, digits=0)} | {_fmt(b, digits=0)} | {ratio_s} | {ops[0]} | {ops[1]} | {chk} |")
    L += ["", f"Pinocchio: {res['notes'].get('pinocchio', '')}. Python contenders: one Python call per "
          "evaluation, arguments already NumPy arrays.", ""]
    L += _fd_discussion(res)

    L += ["## 2. Controller step on the host, ns per call", "",
          "`generated/arm2pm/arm2pm_<id>_step[_f32].c`, inputs of case 1 at t = 0.", "",
          "| controller | double (ns) | float (ns) |", "|---|---:|---:|"]
    for cid, v in res["step_ns"].items():
        L.append(f"| {cid} | {_fmt(v['double'])} | {_fmt(v['float'])} |")
    L.append("")

    loop, lc = res["loop_s"], res["loop_check"]
    steps = lc["steps"]
    L += ["## 3. Closed loop (SPEC §5, 10 s at h = 2e-4, controller `proposed`, case 1)", "",
          f"{steps} samples; each: controller step, 4 plant evaluations (RK4), and every 10th sample "
          "the logged true D (2 more). Seconds for the whole horizon.", "",
          "| loop | s per 10 s run | µs per sample | vs C | max \\|Δ log\\| vs C |", "|---|---:|---:|---:|---:|"]
    for key, label in (("c", "C loop (`run_c`, `runtime/csrc/loop.c`)"),
                       ("python_c", "Python loop over the compiled C (`run_python` + ctypes `CFunction`)"),
                       ("numpy", "hand-written NumPy loop (`bench.numpy_loop`)")):
        fig = loop.get(key)
        if not measured(fig):
            L.append(f"| {label} | {_fmt(fig)} | | | |")
            continue
        ext = f" (extrapolated from {fig['steps_run']} samples)" if fig.get("extrapolated") else ""
        r = median_ratio(fig, loop["c"])
        diff = "" if key == "c" else f"{lc[key]:.1e}"
        L.append(f"| {label}{ext} | {_fmt(fig, digits=3)} | {fig['median'] / steps * 1e6:.2f} | {r:.0f}x | {diff} |")
    cmp_ = res["compare_s"]
    L += ["", "The NumPy loop is the same scheme written independently (closed-form plant of SPEC §1); its "
          "log differs from the C loop's by rounding, which the switching sign(η) of the observer "
          "amplifies over the horizon. The Python loop over the compiled C gives the C loop's numbers "
          "exactly.", "", f"Whole comparison (7 controllers × 5 cases, `run_c`, in process, libraries already built): "
          f"{_fmt(cmp_, ' s', digits=3)}.", ""]

    L += ["## 4. `derive-all` (SymPy derivation + CasADi C) and code size", "",
          "Wall time of the `derive-all` process (start-up included) into a temporary folder; C is "
          "every generated `.c` file (double and float).", "",
          "| arms | wall time (s) | C files | C lines | C bytes | forward-dynamics C lines |",
          "|---|---:|---:|---:|---:|---:|"]
    for key, fig in res["derive_s"].items():
        if key in ROBOTS or key in res.get("robot_check", {}):     # URDF robots: in section 5
            continue
        cs = res["code_size"].get(key, {})
        label = ("default set (arm2pm, arm3dm, UR5, Panda: every controller; the robots baked and with "
                 "derivatives)") if key == "default" else f"`--arm {key[1:]}:dm`"
        L.append(f"| {label} | {_fmt(fig, digits=2)} | {cs.get('files', '')} | {cs.get('lines', 0):,} | "
                 f"{cs.get('bytes', 0):,} | {cs.get('forward_lines', 0):,} |")
    L.append("")

    L += report_robots.section(res)
    if "campaign" in res:
        from .campaign import markdown as campaign_markdown
        L += campaign_markdown(res["campaign"])
    L += report_peers.section(res)
    L += onboard.section(res)
    if "ops" in res:
        L += operations.section(res["ops"])
    L += report_limit.section(res)

    if fw_section:
        L += [fw_section.rstrip(), ""]
    else:
        reason = res["firmware"].get("not_measured", "") if isinstance(res["firmware"], dict) else ""
        L += ["## Firmware (Cortex-M4F, QEMU mps2-an386)", ""]
        if old_fw_section:
            body = old_fw_section.split("\n", 1)[1].strip()
            L += [f"Not re-measured in this run ({reason}); the figures below are from an earlier "
                  "`firmware_figures()` run.", "", body, ""]
        else:
            L += [f"not measured: {reason}", ""]
    return "\n".join(L).rstrip() + "\n"


def _minutes(s) -> str:
    return "not known" if s is None else f"{s / 60:.0f} min"


def _load(v) -> str:
    return "not known" if not v else ", ".join(f"{x:.1f}" for x in v)


def _fd_discussion(res: dict) -> list[str]:
    fd, g, ops = res["fd_ns"], res["goals"], res.get("fd_ops", {})
    lines = ["What the figures say:", ""]
    r2, r6 = g["fd_n2_vs_recursive"]["value"], g["fd_n6_vs_recursive"]["value"]
    trig = lambda k, name: ops.get(k, {}).get(name, {}).get("trig_calls", "?")
    if r2 is not None:
        a, b = fd["n2"]["ftsmc"], fd["n2"]["casadi_recursive"]
        tie = (" Their min–max ranges overlap: at n = 2 the two are a tie within this machine's noise, "
               "and the verdict of the goal can flip from run to run." if a["min"] <= b["max"] and b["min"] <= a["max"] else "")
        lines.append(f"- n = 2: the generated code takes {r2:.2f}× the time of the recursive CasADi ABA "
                     f"({trig('n2', 'ftsmc')} sin/cos calls of 3 different angles against "
                     f"{trig('n2', 'casadi_recursive')} of 2, which gcc pairs into `sincos`).{tie}")
    if r6 is not None:
        lines.append(f"- n = 6: {r6:.2f}× the ABA, with {trig('n6', 'ftsmc')} sin/cos calls "
                     f"(the recursion: {trig('n6', 'casadi_recursive')}).")
    for key, label in (("ablation_generic_solve", "CasADi's generic solve (QR) instead of LDLᵀ"),
                       ("ablation_relative_trig", "sin/cos of relative angle sums"),
                       ("ablation_coriolis_product", "B q' as a matrix product"),
                       ("ablation_plain", "all three, the plain Lagrangian form")):
        r = median_ratio(fd["n6"].get(key), fd["n6"].get("ftsmc"))
        if r is not None:
            lines.append(f"- Ablation, n = 6, {label}: {r:.2f}× the generated code "
                         f"({trig('n6', key)} sin/cos calls).")
    lines += ["- The ablations rebuild the forward dynamics with `ftsmc.derive.functions.forward_spec` "
              "undoing one choice of the generator at a time; they are how the generated form was chosen.", ""]
    return lines



def old_firmware_section(path: Path) -> str | None:
    if not path.exists():
        return None
    m = re.search(r"^## Firmware \(Cortex-M4F, QEMU mps2-an386\)\n.*?(?=^## |\Z)", path.read_text(), re.S | re.M)
    if not m:
        return None
    head, _, body = m.group(0).partition("\n")
    body = body.strip()
    if body.startswith("not measured:"):
        return None
    if body.startswith("Not re-measured"):            # kept from an earlier run already
        body = body.split("\n\n", 1)[1] if "\n\n" in body else ""
    return f"{head}\n\n{body}\n" if body else None

