"""The robots part of the report (issue 9): goals and the BENCHMARKS.md section of :mod:`.robots`,
with one sentence per missed goal saying by how much and what the measurement shows as the cause."""
from __future__ import annotations

from .harness import measured
from .robots import ROBOTS

GOALS = {"fd_robot_vs_recursive": 0.8, "fd_robot_vs_pinocchio": 8.0, "id_robot_vs_recursive": 1.0,
         "derive_7dof_s": 60.0}
SEVEN_DOF = "panda"


def _ratio(a, b) -> float | None:
    """Ratio of the fastest samples: on this shared 2-core machine the medians of one and the same
    C function differ by up to 2x between runs (other jobs' spells), the minima by a few percent."""
    return a["min"] / b["min"] if measured(a) and measured(b) else None


def goals(res: dict, goal) -> None:
    """Adds the robot goals through ``goal(key, value, target, better, what)`` of report.goals."""
    fd, idn, d = res.get("fd_ns", {}), res.get("id_ns", {}), res.get("derive_s", {})
    for r in ROBOTS:
        f, i = fd.get(r, {}), idn.get(r, {})
        goal(f"fd_{r}_vs_recursive", _ratio(f.get("ftsmc"), f.get("casadi_recursive")), GOALS["fd_robot_vs_recursive"],
             "lower", f"{r}: generated forward / CasADi ABA (time ratio, fastest samples, <= 0.8)")
        goal(f"fd_{r}_vs_pinocchio", _ratio(f.get("pinocchio_cxx"), f.get("ftsmc")), GOALS["fd_robot_vs_pinocchio"],
             "higher", f"{r}: Pinocchio C++ aba / generated forward (speed-up, fastest samples, >= 8)")
        goal(f"id_{r}_vs_recursive", _ratio(i.get("ftsmc"), i.get("casadi_recursive")), GOALS["id_robot_vs_recursive"],
             "lower", f"{r}: generated inverse / CasADi RNEA (time ratio, fastest samples, <= 1)")
    fig = d.get(SEVEN_DOF)
    goal("derive_7dof_s", fig["median"] if measured(fig) else None, GOALS["derive_7dof_s"], "lower",
         f"derive-all --urdf {SEVEN_DOF} (7 joints) with every controller (s, < 60)")


def _fmt(fig) -> str:
    """Fastest sample first (the figure the ratios use), then median and max."""
    if not measured(fig):
        reason = fig.get("not_measured", "-") if isinstance(fig, dict) else "-"
        return f"not measured: {reason}"
    return f"**{fig['min']:,.0f}** ({fig['median']:,.0f}, {fig['max']:,.0f})"


def _checks(chk: dict) -> str:
    return "; ".join(f"{k.replace('casadi_recursive', 'casadi').replace('pinocchio_cxx', 'pinocchio')} "
                     f"{v:.0e}" for k, v in chk.items()) or "–"


def _why(res: dict, key: str, g: dict) -> str | None:
    """One sentence for a missed goal: by how much, and what the measurement shows behind it."""
    r = SEVEN_DOF if key.startswith("derive") else key.split("_")[1]
    v, t = g["value"], g["target"]
    if key.startswith("derive"):
        return f"- derive-all of the {r}: {v:.1f} s, {v - t:.1f} s ({v / t - 1:.0%}) over the {t:g} s target."
    kind = key.split("_")[0]
    figs = res.get("fd_ns" if kind == "fd" else "id_ns", {}).get(r, {})
    ops = res.get("robot_ops", {}).get(r, {}).get(kind, {})
    a, b = ops.get("ftsmc"), ops.get("casadi_recursive")
    what = "forward" if kind == "fd" else "inverse"
    if key.endswith("pinocchio"):
        ours, pin = figs["ftsmc"]["min"], figs["pinocchio_cxx"]["min"]
        rec = figs.get("casadi_recursive")
        also = (f"; the recursive CasADi ABA, which does about the same arithmetic, takes {rec['min']:,.0f} ns"
                if measured(rec) else "")
        return (f"- {r}, forward vs Pinocchio: {v:.1f}× faster than Pinocchio's C++ `aba` ({pin:,.0f} ns against "
                f"{ours:,.0f} ns), short of {t:g}× by a factor {t / v:.2f}: the goal needs ≤ {pin / t:,.0f} ns "
                f"per call, {ours / (pin / t):.2f}× less time than the generated code takes here{also}.")
    base = "ABA" if kind == "fd" else "RNEA"
    med = (figs["ftsmc"]["median"] / figs["casadi_recursive"]["median"]
           if measured(figs.get("ftsmc")) and measured(figs.get("casadi_recursive")) else None)
    ops_s = (f"the generated C executes {a:,} CasADi instructions against {b:,} of the recursive {base} "
             f"({a / b:.2f}×)" if a and b else "instruction counts not available")
    if a and b and a / b > t:
        cause = f"; {ops_s}, so its form does about as much arithmetic as the recursion or more"
    else:
        cause = f"; {ops_s}"
    noise = "" if med is None else f" (ratio of the medians {med:.2f}×)"
    return (f"- {r}, {what}: {v:.2f}× the CasADi {base}{noise}, {v / t - 1:.0%} over the target "
            f"({t:g}×){cause}.")


def section(res: dict) -> list[str]:
    """``## 5. Robots from URDF`` of BENCHMARKS.md."""
    fd, idn, d = res.get("fd_ns", {}), res.get("id_ns", {}), res.get("derive_s", {})
    chk, ops, g = res.get("robot_check", {}), res.get("robot_ops", {}), res.get("goals", {})
    L = ["## 5. Robots from URDF (issue 9): dynamics ns per call", "",
         "The shipped UR5 and Franka Panda (7 arm joints, fingers locked; robot folders `robots/<name>`), the KUKA "
         "iiwa (pybullet's `kuka_iiwa/model.urdf`, made by `ftsmc new --no-tune` in the bench's temporary folder, "
         "never shipped) and any folder given with `--robot DIR`. Contenders: "
         "**ftsmc generated** (`<robot>_dynamics_forward` / `_inverse`); a recursive ABA / RNEA written in "
         "CasADi SX from the manifest's kinematic chain (`runtime/bench/spatial.py`, Featherstone's spatial "
         "algebra, same codegen options, `-O2`); Pinocchio's C++ `aba` / `rnea` on the same chain and "
         "inertias (`runtime/csrc/bench_pinocchio_chain.cpp`, `g++ -O2 -DNDEBUG`). Forward dynamics "
         "includes the friction Fc tanh(q'/vs) + Fv q' in every contender (Pinocchio: subtracted from τ "
         "before `aba`). Timing at the URDF's inertias and a random state; before timing, every pair was "
         "compared on 50 random states with the URDF inertias scaled per body (max |Δ| / max(1, |x|), "
         "last column; a contender is timed only if it agrees with the others to 1e-10).", "",
         "**Figures here are the fastest of many short samples** (bold; then the median and the slowest), "
         "and the ratios and goals use them: C samples of 2 ms, round-robin over the contenders; on this "
         "shared machine the median of one and the same C function moved by up to 2× between runs while "
         "the minimum stayed within a few percent (noise only adds time).", "",
         "| robot | dynamics | ftsmc (ns) | CasADi recursive (ns) | Pinocchio C++ (ns) | ftsmc / recursive | "
         "Pinocchio / ftsmc | CasADi instructions ftsmc / recursive | check |",
         "|---|---|---:|---:|---:|---:|---:|---:|---|"]
    robots = list(ROBOTS) + [k for k in chk if k not in ROBOTS]        # with the folders of --robot DIR
    for r in robots:
        for kind, figs, label in (("fd", fd.get(r, {}), "forward (ABA)"), ("id", idn.get(r, {}), "inverse (RNEA)")):
            ours, rec, pin = figs.get("ftsmc"), figs.get("casadi_recursive"), figs.get("pinocchio_cxx")
            q1, q2 = _ratio(ours, rec), _ratio(pin, ours)
            o = ops.get(r, {}).get(kind, {})
            L.append(f"| {r} | {label} | {_fmt(ours)} | {_fmt(rec)} | {_fmt(pin)} | "
                     f"{'' if q1 is None else f'{q1:.2f}'} | {'' if q2 is None else f'{q2:.1f}'} | "
                     f"{o.get('ftsmc', '–')} / {o.get('casadi_recursive', '–')} | {_checks(chk.get(r, {}).get(kind, {}))} |")
    L += ["", "`derive-all --urdf FILE --name ROBOT` with every controller, into a temporary folder "
          "(wall time of the process, s): " + "; ".join(
              f"{r} {d[r]['median']:.1f} ({d[r]['min']:.1f}–{d[r]['max']:.1f})" if measured(d.get(r))
              else f"{r} {_fmt(d.get(r))}" for r in robots) + ".", ""]
    missed = [s for k, v in g.items() if k in _robot_goal_keys() and v["met"] is False
              for s in [_why(res, k, v)] if s]
    if missed:
        L += ["Goals missed (from this run):", "", *missed, ""]
    return L


def _robot_goal_keys() -> set[str]:
    """The keys :func:`goals` adds (asked of it, so the two cannot drift apart)."""
    keys = set()
    goals({}, lambda key, *rest: keys.add(key))
    return keys
