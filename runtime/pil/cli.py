"""``ftsmc pil``: the exported firmware controls the arm from an emulated MCU, in lockstep with
the plant on the host (SPEC §13; docs/pil.md).

Writes, per case, trajectory.csv (simulate's columns plus qm, dqm, tau_cmd), metrics.json,
plant.json, pil.json and figures; firmware/ holds the bundle it ran (as ``ftsmc export`` writes
it, plus the PIL board and program) and firmware.elf. Outputs are staged and appear whole or not
at all (runtime.files).
"""
from __future__ import annotations

import shutil
import tempfile
from dataclasses import replace
from pathlib import Path

from .. import files, scenario
from ..experiments import _case, _figures, print_metrics, write_csv
from ..problem import problem
from . import firmware, loop, report, transport, world

MARKER = ".ftsmc-pil"


def register(sub) -> None:
    p = sub.add_parser("pil", help="the exported firmware in the loop: QEMU Cortex-M4F/M7 against the plant",
                       description=__doc__.splitlines()[0])
    p.add_argument("--robot", default=None, metavar="DIR|NAME",
                   help="a robot folder made by ftsmc new, or a shipped robot (ur5, panda); default the paper's arm")
    p.add_argument("--controller", default="proposed", help="controller id (default proposed)")
    p.add_argument("--precision", default="float", help="float (default) or double")
    p.add_argument("--bake", action="store_true", help="fold the scenario's parameters into the code")
    p.add_argument("--core", default="m4f", help="m4f (QEMU mps2-an386, default) or m7 (mps2-an500)")
    p.add_argument("--plant", default="generated", metavar="|".join(world.PLANTS),
                   help="true plant on the host: generated (default) or mujoco (URDF robots)")
    p.add_argument("--case", default="1", help="initial-state case 1..5, or all")
    p.add_argument("--clock-mhz", type=float, default=None,
                   help="core clock for the period share (default 168 for the M4F, 480 for the M7)")
    p.add_argument("--scenario", type=Path, default=None, help="scenario TOML merged over the default (SPEC §5)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one scenario field, e.g. --set horizon=0.5 (repeatable)")
    p.add_argument("--timeout", type=float, default=transport.TIMEOUT,
                   help=f"seconds the firmware may take to answer one exchange (default {transport.TIMEOUT:g})")
    p.add_argument("--out", required=True, help="output folder (new, empty, or a previous pil run's)")
    p.add_argument("--force", action="store_true", help="write into a non-empty folder that no pil run wrote")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(run=run)


def run(args) -> int:
    scen = scenario.load(args.scenario, args.set, robot=args.robot)
    clock = firmware.check_core(args.core, args.clock_mhz)
    if args.precision not in ("float", "double"):
        raise ValueError(f"--precision must be float or double (got {args.precision!r})")
    if args.plant not in world.PLANTS:
        raise ValueError(f"--plant must be generated or mujoco (got {args.plant!r})")
    if not args.timeout > 0:
        raise ValueError(f"--timeout must be > 0 s (got {args.timeout:g})")
    ncase = len(scen.cases)
    cases = list(range(1, ncase + 1)) if args.case == "all" else [_case(args.case, ncase)]
    for case in cases:
        problem(scen, args.controller, case)        # the controller exists and its gains hold
    firmware.require_tools()
    stage = files.Staged(args.out, MARKER, args.force, {"generator": "ftsmc pil", "controller": args.controller,
                                                        "precision": args.precision, "core": args.core})
    with stage, tempfile.TemporaryDirectory(prefix="ftsmc-pil-") as tmp:
        work = Path(tmp)
        bundle = stage.path("firmware/README.md").parent
        for rel, text in firmware.bundle_files(scen, args.controller, args.precision, args.bake,
                                               lambda m: print(m, flush=True)).items():
            stage.write(f"firmware/{rel}", text)
        velocity = firmware.reads_velocity((bundle / "include" / "ftsmc.h").read_text())
        print(f"building the firmware ({firmware.NAMES[args.core]}) and the host loop ...", flush=True)
        elf = firmware.build_arm(bundle, work, args.core)
        host = firmware.build_host(bundle, work)
        sizes = firmware.sizes(elf)
        shutil.copyfile(elf, stage.path("firmware/firmware.elf"))
        summary = {}
        for case in cases:
            sub = "" if len(cases) == 1 else f"case{case}/"
            summary[case] = one_case(args, scen, case, stage, sub, work, elf, host, sizes, clock, velocity)
        if len(cases) > 1:
            stage.write("pil.json", files.json_text({str(c): v for c, v in summary.items()}))
    return 0


def _loop(cmd, work: Path, args, name: str, scen, case: int, velocity: bool):
    prob = problem(scen, args.controller, case)
    plant = world.PLANTS[args.plant](prob, prob.world())      # the scenario's sensing (runtime.sensing.World)
    with transport.Link(cmd, work, args.precision, name, args.timeout) as link:
        run = loop.lockstep(link, prob, plant, velocity)
    return prob, plant, run


def one_case(args, scen, case, stage, sub, work, elf, host, sizes, clock, velocity) -> dict:
    """The PIL run of one case, its host twin, and their files under ``sub``."""
    import numpy as np
    counts_file = work / f"counts{case}.txt"
    cmd = firmware.qemu_command(args.core, elf, counts_file)
    print(f"case {case}: firmware in QEMU {firmware.CORES[args.core][0]} ...", flush=True)
    prob, plant, run = _loop(cmd, work, args, "firmware", scen, case, velocity)
    counts = np.loadtxt(counts_file, dtype=np.int64, ndmin=1)
    if len(counts) != prob.n_steps:
        raise transport.PILError(f"the instruction counter saw {len(counts)} calls of ftsmc_step, not {prob.n_steps}")
    print(f"case {case}: host C loop of the same sources ...", flush=True)
    _, _, twin = _loop([str(host)], work, args, "host loop", scen, case, velocity)
    entries = {"engine": plant.engine, "model": prob.model, "entries": plant.entries()}
    traj, twin_traj = report.trajectory(prob, run, case, entries), report.trajectory(prob, twin, case, entries)
    m, m_twin = report.run_metrics(scen, args.controller, traj), report.run_metrics(scen, args.controller, twin_traj)
    equiv = report.equivalence(args.controller, args.precision, traj, twin_traj, m, m_twin, prob.h)
    machine = firmware.CORES[args.core][0]
    info = report.pil_json(core=args.core, machine=machine, cpu=firmware.NAMES[args.core], precision=args.precision,
                           baked=args.bake, controller=args.controller, model=prob.model, case=case,
                           plant=plant.engine, prob=prob, counts=counts, sizes=sizes, clock_mhz=clock, run=run,
                           equiv=equiv, sensing=scen.world.describe())
    write_csv(replace(traj, qm=run.qm, dqm=run.dqm, tau_cmd=run.tau_cmd), stage.path(sub + "trajectory.csv"),
              ".17g")                                                                    # exact: recomputable
    stage.write(sub + "metrics.json", files.json_text(m))
    stage.write(sub + "plant.json", files.json_text(entries))
    stage.write(sub + "pil.json", files.json_text(info))
    print_metrics(f"{args.controller}, case {case} (firmware in the loop):", m)
    ins = info["instructions"]
    print(f"  instructions/step {ins['min']}–{ins['max']} (mean {ins['mean']:.0f}); "
          f"{info['period_share']['mean']:.1%} of h at {clock:g} MHz (lower bound); stack {run.stack_bytes} B; "
          f"flash {sizes['flash_bytes']} B; RAM {sizes['ram_bytes']} B; "
          f"{info['throughput_periods_per_s']:.0f} periods/s")
    print(f"  vs host C loop: max |dq| {equiv['max_abs_dq_rad']:.3g} rad; "
          + ("no divergence" if equiv["first_divergence"] is None else
             f"diverges (> {report.EQUAL_Q:g} rad) from sample {equiv['first_divergence']['sample']}")
          + f"; {'holds' if equiv['holds'] else 'does NOT hold'}", flush=True)
    if not args.no_figures:
        _figures("single_run_figures", traj, stage.root / sub, scen.settle_tol, m)
    return info
