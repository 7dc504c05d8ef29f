"""``ftsmc simulate`` and ``ftsmc compare``: the paper's Section IV runs, written to a folder.

Runs log every sample (metrics need the full rate, e.g. the chattering of sign laws) unless that
log would exceed FULL_RATE_LOG_BYTES; then they log, and compute metrics from, every
``log_every``-th sample. trajectory.csv keeps every ``log_every``-th row. Outputs appear only
when the run succeeds (staged, then renamed into --out; see runtime.files).
"""
from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from . import files, metrics, scenario, verdicts
from .scenario import Sampled, Scenario
from .verdicts import section4
from .simulate import CONTROLLER_IDS, PLANTS, Trajectory, controller_gains, log_bytes, simulate

MARKER = ".ftsmc-run"             # lists the files a run wrote into --out (runtime.files)
FULL_RATE_LOG_BYTES = 2**28       # above this, metrics use the log_every-decimated log


def _add_common(p):
    p.add_argument("--scenario", type=Path, default=None, help="TOML file merged over the default (SPEC §5)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one field, e.g. --set gains.kap1=10 (repeatable)")
    p.add_argument("--plant", default="generated", metavar="|".join(PLANTS),
                   help="true plant: generated (RK4 of the generated dynamics, default) or mujoco (URDF robots)")
    p.add_argument("--robot", default=None, metavar="DIR|NAME",
                   help="a robot folder made by ftsmc new, or a shipped robot (ur5, panda); default the paper's arm")
    p.add_argument("--out", required=True, help="output folder (new, empty, or a previous run's)")
    p.add_argument("--force", action="store_true",
                   help="write into a non-empty folder that no run wrote (only the run's own files are replaced)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")


def register(sub) -> None:
    p = sub.add_parser("simulate", help="one controller, one or all initial-state cases (Figs. 3-13)")
    _add_common(p)
    p.add_argument("--controller", default="proposed", help=f"one of {', '.join(CONTROLLER_IDS)}")
    p.add_argument("--case", default="1", help="initial-state case 1..5, or all")
    p.set_defaults(run=run_simulate)
    p = sub.add_parser("compare", help="the seven controllers of SPEC §6 on all cases (Table II, Figs. 14-18)")
    _add_common(p)
    p.add_argument("--case", type=int, default=1, help="case shown in the table and figures (default 1)")
    p.set_defaults(run=run_compare)


def _load(args) -> Scenario:
    return scenario.load(args.scenario, args.set, robot=args.robot)


def _full_rate(scen: Scenario) -> bool:
    return log_bytes(scen, 1) <= FULL_RATE_LOG_BYTES


def run(scen: Scenario, controller: str, case: int, plant: str = "generated") -> tuple[Trajectory, dict]:
    """One run and its metrics; the returned trajectory is at the rate the metrics used."""
    traj = simulate(scen.replace(log_every=1) if _full_rate(scen) else scen, controller, case, plant=plant)
    m = metrics.compute(traj, scen.settle_tol, controller_gains(scen, controller), list(scen.tau_max))
    m["joints"] = scen.robot.joints      # column j of q, tau, ...
    return traj, m


def _every(scen: Scenario) -> int:
    """Decimation from the log of :func:`run` to the scenario's log_every."""
    return scen.log_every if _full_rate(scen) else 1


def _decimate(traj: Trajectory, k: int) -> Trajectory:
    sl = slice(None, None, k)
    opt = lambda v: None if v is None else v[sl]       # noqa: E731
    return replace(traj, t=traj.t[sl], q=traj.q[sl], dq=traj.dq[sl], qd=traj.qd[sl], tau=traj.tau[sl],
                   s=traj.s[sl], D=traj.D[sl], D_hat=traj.D_hat[sl], k3=opt(traj.k3), dt=traj.dt * k,
                   dqd=opt(traj.dqd), qm=opt(traj.qm), dqm=opt(traj.dqm), tau_cmd=opt(traj.tau_cmd))


def write_csv(traj: Trajectory, path: Path, fmt: str = ".10g") -> None:
    """trajectory.csv (tau: the applied torque; qm, dqm: what the controller read and the velocity
    it used; tau_cmd: its command after saturation; SPEC §13); ``path`` is a staging path
    (runtime.files); ``fmt``: of every value."""
    n = traj.q.shape[1]
    blocks = [("q", traj.q), ("dq", traj.dq), ("qd", traj.qd), ("tau", traj.tau), ("s", traj.s),
              ("D", traj.D), ("D_hat", traj.D_hat)] + ([("k3", traj.k3)] if traj.k3 is not None else [])
    blocks += [(name, v) for name, v in (("qm", traj.qm), ("dqm", traj.dqm), ("tau_cmd", traj.tau_cmd)) if v is not None]
    header = ["t"] + [f"{name}{j + 1}" for name, _ in blocks for j in range(n)]
    data = np.column_stack([traj.t] + [b for _, b in blocks])
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows([format(v, fmt) for v in row] for row in data)    # streamed, row by row


def _fmt(v) -> str:
    return "n/a" if v is None else f"{v:.4g}"


def print_metrics(title: str, m: dict) -> None:
    print(title)
    for key in metrics.KEYS:
        print(f"  {key:15s} " + "  ".join(f"joint {j + 1}: {_fmt(v):>10s}" for j, v in enumerate(m[key])))


def _figures(kind: str, *a) -> list[Path]:
    from . import plots        # matplotlib only when figures are asked for
    return getattr(plots, kind)(*a)


def run_simulate(args) -> int:
    scen = _load(args)
    ncase = len(scen.cases)
    cases = list(range(1, ncase + 1)) if args.case == "all" else [_case(args.case, ncase)]
    stage = files.Staged(args.out, MARKER, args.force, {"generator": "ftsmc simulate"})
    if not _full_rate(scen):
        print(f"note: long run: metrics from every {scen.log_every}-th sample (log_every)", flush=True)
    trajs, results = [], {}
    with stage:
        for case in tqdm(cases, desc=f"simulate {args.controller}", unit="run", disable=len(cases) == 1):
            traj, m = run(scen, args.controller, case, args.plant)
            sub = "" if len(cases) == 1 else f"case{case}/"
            kept = _decimate(traj, _every(scen))
            write_csv(kept, stage.path(sub + "trajectory.csv"))
            stage.write(sub + "metrics.json", files.json_text(m))
            stage.write(sub + "plant.json", files.json_text(traj.plant))
            print_metrics(f"{args.controller}, case {case}:", m)
            trajs.append(traj)                  # figures: every sample the metrics used (no aliasing)
            results[case] = m
        if not args.no_figures:
            figs = _figures("single_run_figures", trajs[0], stage.root, scen.settle_tol, results[cases[0]])
            if len(cases) > 1:
                labels = [f"case {c}: q0={list(scen.cases[c - 1].q0)}, dq0={list(scen.cases[c - 1].dq0)}" for c in cases]
                figs += _figures("cases_figures", trajs, stage.root, labels, scen.settle_tol,
                                 [results[c] for c in cases])
            print(f"{len(figs)} figures in {stage.folder}")
        if len(cases) > 1:
            stage.write("metrics.json", files.json_text({str(c): m for c, m in results.items()}))
        if isinstance(scen.reference, Sampled):
            info = reference_record(scen.reference)
            stage.write("reference.json", files.json_text(info))
            print(f"reference: {info['kind']} {info['file']}, ends at {info['end']:.6g} s"
                  + (f"; waypoints reached at t = {', '.join(f'{t:.6g}' for t in info['times'])} s"
                     if info["kind"] == "waypoints" else ""), flush=True)
    return 0


def reference_record(ref: Sampled) -> dict:
    """reference.json: the file reference a run followed (waypoints: when each is reached)."""
    out = {"kind": ref.kind, "file": ref.path, "sha256": ref.sha256, "joints": list(ref.joints), "end": ref.end}
    if ref.kind == "waypoints":
        out.update(times=list(ref.times), hold=ref.hold, velocity=list(ref.limits[0]),
                   acceleration=list(ref.limits[1]), jerk=list(ref.limits[2]))
    return out


def _case(text: str, ncase: int) -> int:
    try:
        k = int(text)
    except ValueError:
        raise ValueError(f"--case must be an integer in 1..{ncase} or all (got {text!r})") from None
    if not 1 <= k <= ncase:
        raise ValueError(f"--case must be an integer in 1..{ncase} or all (got {k})")
    return k


def comparison(scen: Scenario, progress: bool = True, plant: str = "generated",
               full_case: int | None = None) -> tuple[dict, dict, dict]:
    """Every controller on every case: ({cid: {case: metrics}}, {cid: {case: Trajectory}},
    {cid: {case: verdict evidence}}). The evidence (runtime.verdicts.section4.run_evidence) comes from
    the runs the metrics used; trajectories keep every log_every-th sample, those of ``full_case``
    every sample (figures draw its switching torques without aliasing)."""
    ncase = len(scen.cases)
    runs = [(c, k) for c in CONTROLLER_IDS for k in range(1, ncase + 1)]
    table: dict = {c: {} for c in CONTROLLER_IDS}
    trajs: dict = {c: {} for c in CONTROLLER_IDS}
    ev: dict = {c: {} for c in CONTROLLER_IDS}
    for cid, case in tqdm(runs, desc="compare", unit="run", disable=not progress):
        traj, m = run(scen, cid, case, plant)
        table[cid][case], ev[cid][case] = m, section4.run_evidence(traj)
        trajs[cid][case] = traj if case == full_case else _decimate(traj, _every(scen))
    return table, trajs, ev


def table_rows(table: dict, case: int) -> tuple[list[str], list[list]]:
    """Header and rows of Table II: controller, metrics per joint, worst settling time over the cases."""
    n = len(next(iter(table.values()))[case]["IAE"])
    header = ["controller"] + [f"{k}_{j + 1}" for k in metrics.TABLE_KEYS for j in range(n)] + ["settling_time_worst_case"]
    rows = []
    for cid, per_case in table.items():
        m = per_case[case]
        worst = [max(v) if None not in v else None
                 for v in [[pc["settling_time"][j] for pc in per_case.values()] for j in range(n)]]
        worst = None if None in worst else max(worst)
        rows.append([cid] + [m[k][j] for k in metrics.TABLE_KEYS for j in range(n)] + [worst])
    return header, rows


def joint_tables(table: dict, case: int, joints: list[str]) -> list[str]:
    """Table II for many joints: one Markdown table per index, controllers x joints (+ worst)."""
    md = [f"Case {case}; joints: " + ", ".join(f"{j + 1} = {name}" for j, name in enumerate(joints)), ""]
    for key in metrics.KEYS:
        md += [f"**{key}**", "", "| controller | " + " | ".join(str(j + 1) for j in range(len(joints))) + " | max |",
               "|---|" + "---:|" * (len(joints) + 1)]
        for cid, per_case in table.items():
            v = per_case[case][key]
            worst = None if None in v else max(v)
            md.append(f"| {cid} | " + " | ".join(_fmt(x) for x in v) + f" | {_fmt(worst)} |")
        md.append("")
    return md


def run_compare(args) -> int:
    scen = _load(args)
    _case(str(args.case), len(scen.cases))
    stage = files.Staged(args.out, MARKER, args.force, {"generator": "ftsmc compare"})
    with stage:
        table, trajs, runs = comparison(scen, plant=args.plant, full_case=args.case)
        stage.write("plant.json", files.json_text(trajs["proposed"][1].plant))     # the same for every run
        header, rows = table_rows(table, args.case)
        with open(stage.path("table.csv"), "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows([[r[0]] + ["" if v is None else f"{v:.6g}" for v in r[1:]] for r in rows])
        joints = scen.robot.joints
        if len(joints) <= 3:
            md = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            md += ["| " + " | ".join([r[0]] + [_fmt(v) for v in r[1:]]) + " |" for r in rows]
        else:
            md = joint_tables(table, args.case, joints)
        over = verdicts.above(scen.horizon)            # a case not settled by the horizon: censored (SPEC §12)
        st = ["", f"Settling time (s, max over joints) per case ('{over}': not settled by the horizon, censored):", "",
              "| controller | " + " | ".join(f"case {k}" for k in sorted(table["proposed"])) + " | censored |",
              "|---|" + "---|" * (len(table["proposed"]) + 1)]
        for cid, per_case in table.items():
            vals = [None if None in m["settling_time"] else max(m["settling_time"]) for _, m in sorted(per_case.items())]
            st.append(f"| {cid} | " + " | ".join(over if v is None else _fmt(v) for v in vals)
                      + f" | {vals.count(None)} |")
        stage.write("table.md", "\n".join(md + st) + "\n")
        stage.write("metrics.json", files.json_text({c: {str(k): m for k, m in pc.items()} for c, pc in table.items()}))
        print("\n".join(md + st))
        ev = section4.evidence(runs, scen, args.case)
        stage.write("evidence.json", files.json_text(ev))
        claims = section4.claims(table, ev, scen.tau_max)
        stage.write("verdicts.json", files.json_text({"claims": claims}))
        stage.write("verdicts.md", verdicts.table(claims))
        print("\n" + verdicts.table(claims), end="")
        if not args.no_figures:
            figs = _figures("compare_figures", {c: trajs[c][args.case] for c in CONTROLLER_IDS}, stage.root,
                            scen.settle_tol, {c: table[c][args.case] for c in CONTROLLER_IDS})
            if len(joints) > 3:                     # one panel for all joints: norms over them
                from .plots_robots import norm_figures
                figs += norm_figures({c: trajs[c][args.case] for c in CONTROLLER_IDS}, stage.root,
                                     scen.settle_tol, list(scen.tau_max), joints)
            print(f"{len(figs)} figures in {stage.folder}")
    return 0
