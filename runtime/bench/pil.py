"""PIL figures for BENCHMARKS.md (issue 23): ``ftsmc pil`` of every controller on the paper's arm,
the UR5 and the Panda, float baked on the Cortex-M4F and double on the Cortex-M7 (runtime
parameters), case 1 over a short horizon: instructions per step (min/mean/max, counted by the
emulator), stack, flash, RAM, the share of a 1/2/5 kHz period at 168 MHz (M4F) and 480 MHz (M7),
and the PIL throughput (control periods per wall second).

``python -m ftsmc.runtime.bench.pil [--horizon S] [--robots arm2pm,ur5,panda] [--controllers IDS]
[--set K=V]... [--md FILE]`` prints the Markdown section, or writes it (atomically) into FILE
(e.g. BENCHMARKS-pil.md, linked from docs/benchmarks.md) under a header naming the command that
wrote it, the machine and its load average; it never writes BENCHMARKS.md. By default the bundles
are built with ``sensing.velocity = "difference"`` (SPEC §13: the firmware estimates q' from q),
the configuration of the Panda goal; ``--set`` adds or replaces scenario fields.
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import tempfile
from pathlib import Path

from .. import cli, files, robot as robot_mod
from .machine import machine

BUILDS = (("float", "m4f", True), ("double", "m7", False))     # (precision, core, baked)
CLOCKS = {"m4f": 168.0, "m7": 480.0}
RATES_KHZ = (1, 2, 5)
PANDA_GOAL = 10_000          # instructions per step, Panda proposed float baked on the M4F
THROUGHPUT_GOAL = 2_000      # periods per wall second
SECTION = "## Firmware in the loop (ftsmc pil)"
# the difference estimator at the drive preset's cutoff 0.1 / h (h = 0.2 ms on the three robots)
SENSING = ("sensing.velocity=difference", "sensing.cutoff_hz=500")
MD_HEADER = "# PIL benchmarks\n\nWritten by `python -m ftsmc.runtime.bench.pil`"


def pil_figures(robots=("arm2pm", "ur5", "panda"), horizon: float = 0.1, progress=None, controllers=None,
                sets=SENSING) -> dict:
    """robot -> build key -> controller -> pil.json of one ``ftsmc pil`` run (``sets``: scenario
    overrides of every run; ``controllers``: a subset of each robot's, default all)."""
    say = progress or (lambda msg: None)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rob in robots:
            name = None if rob == "arm2pm" else rob
            ids = [c for c in robot_mod.load(name).controllers if controllers is None or c in controllers]
            for precision, core, baked in BUILDS:
                key = f"{precision}_{'baked' if baked else 'runtime'}_{core}"
                for cid in ids:
                    say(f"  pil {rob} {cid} {key} ...")
                    folder = Path(tmp) / f"{rob}_{key}_{cid}"
                    argv = ["pil", "--controller", cid, "--precision", precision, "--core", core,
                            "--clock-mhz", str(CLOCKS[core]), "--set", f"horizon={horizon}", "--no-figures",
                            "--out", str(folder)] + (["--bake"] if baked else []) + (["--robot", name] if name else []) \
                        + [a for kv in sets for a in ("--set", kv)]
                    if cli.main(argv) != 0:
                        raise RuntimeError(f"ftsmc {' '.join(argv)} failed")
                    out.setdefault(rob, {}).setdefault(key, {})[cid] = json.loads((folder / "pil.json").read_text())
    return out


def markdown(fig: dict, horizon: float, sets=SENSING, command: str | None = None) -> str:
    rows = ["| robot | build | controller | instructions/step min / mean / max | stack (B) | flash (B) | RAM (B) | "
            + " | ".join(f"share of {r} kHz" for r in RATES_KHZ) + " | PIL periods/s | equivalence |",
            "|---|---|---|---:|---:|---:|---:|" + "---:|" * len(RATES_KHZ) + "---:|---|"]
    for rob, builds in fig.items():
        for key, per in builds.items():
            prec, kind, core = key.split("_")
            for cid, p in per.items():
                ins, clock = p["instructions"], p["clock_mhz"]
                shares = " | ".join(f"{ins['mean'] * r * 1e3 / (clock * 1e6):.1%}" for r in RATES_KHZ)
                eq = p["equivalence"]
                rows.append(f"| {rob} | {prec} {kind}, {core.upper()} {clock:g} MHz | {cid} | {ins['min']} / "
                            f"{ins['mean']:.0f} / {ins['max']} | {p['stack_bytes']} | {p['flash_bytes']} | "
                            f"{p['ram_bytes']} | {shares} | {p['throughput_periods_per_s']:.0f} | "
                            f"{'holds' if eq['holds'] else 'NOT'} (max dq {eq['max_abs_dq_rad']:.2g} rad) |")
    lines = []
    first = next(p for b in fig.values() for per in b.values() for p in per.values())
    panda = fig.get("panda", {}).get("float_baked_m4f", {}).get("proposed")
    if panda:
        m = panda["instructions"]["mean"]
        lines.append(f"- **Goal**: Panda proposed, float baked on the M4F, <= {PANDA_GOAL:,} instructions per step: "
                     f"mean {m:.0f}, max {panda['instructions']['max']} — "
                     + ("met" if panda["instructions"]["max"] <= PANDA_GOAL else
                        f"NOT met, over by {panda['instructions']['max'] - PANDA_GOAL} ({panda['instructions']['max'] / PANDA_GOAL - 1:.0%})")
                     + f" (sensing: {sensing_text(panda['sensing'])}).")
    tp = [p["throughput_periods_per_s"] for b in fig.values() for per in b.values() for p in per.values()]
    lines.append(f"- **Goal**: PIL throughput >= {THROUGHPUT_GOAL:,} periods per wall second: {min(tp):.0f}–{max(tp):.0f} "
                 f"over these runs ({sum(t >= THROUGHPUT_GOAL for t in tp)} of {len(tp)} met), on a shared machine.")
    return f"""{SECTION}

`ftsmc pil`, case 1, {horizon:g} s at the scenario's h, scenario overrides `{' '.join(sets) or 'none'}`
(sensing: {sensing_text(first['sensing'])});
float with baked parameters on the Cortex-M4F (QEMU mps2-an386) and double with runtime parameters
on the Cortex-M7 (mps2-an500); produced by `{command or f'python -m ftsmc.runtime.bench.pil --horizon {horizon:g}'}`.

{chr(10).join(rows)}

- **instructions/step**: guest instructions of each `ftsmc_step` call counted by a QEMU TCG plugin
  (instructions, not cycles: QEMU does not model timing). The share of a period is
  mean instructions / (clock / rate), a lower bound on the share of cycles.
- **stack**: high-water mark of the whole PIL program by stack painting; **flash** = text + data,
  **RAM** = data + bss of the linked PIL firmware (its board and frame code included).
- **PIL periods/s**: control periods per wall second of the lockstep loop (QEMU and the host plant
  alternate; the machine is shared, so this is a floor).
{chr(10).join(lines)}
"""


def sensing_text(d: dict) -> str:
    from ..sensing import text
    return text(d)


def recorded(section: str, command: str) -> str:
    """The file ``--md`` writes: MD_HEADER, the command, the machine and its load, the section."""
    m = machine()
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return (f"{MD_HEADER} (`{command}`), not by hand and not by `ftsmc bench`; linked from "
            f"docs/benchmarks.md.\n\nMachine: {m['cpu']}, {m['cores']} cores, {m['os']}; load average (1, 5, 15 min) "
            f"at the end of the run: {load} (a shared machine: the PIL throughput is a floor; the instruction "
            f"counts do not depend on load).\n\n{section}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=0.1, help="seconds per run (default 0.1)")
    ap.add_argument("--robots", default="arm2pm,ur5,panda", help="comma-separated (default arm2pm,ur5,panda)")
    ap.add_argument("--controllers", default=None, help="comma-separated subset of each robot's controllers (default all)")
    ap.add_argument("--set", action="append", default=None, metavar="KEY=VALUE",
                    help=f"scenario override of every run (repeatable; default {' '.join(SENSING)})")
    ap.add_argument("--md", type=Path, default=None, help="write the section into this file (one this command wrote, or new)")
    args = ap.parse_args(argv)
    if not args.horizon > 0:
        ap.error(f"--horizon must be > 0 (got {args.horizon})")
    if args.md is not None:
        if args.md.is_dir() or not args.md.absolute().parent.is_dir():
            ap.error(f"--md {args.md} must name a file in an existing folder")
        if args.md.exists() and not args.md.read_text(errors="replace").startswith(MD_HEADER):
            ap.error(f"--md {args.md} exists and was not written by this command (no '{MD_HEADER.splitlines()[0]}' header)")
    sets = tuple(args.set) if args.set is not None else SENSING
    controllers = None if args.controllers is None else args.controllers.split(",")
    command = "python -m ftsmc.runtime.bench.pil " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    fig = pil_figures(args.robots.split(","), args.horizon, progress=lambda m: print(m, flush=True),
                      controllers=controllers, sets=sets)
    section = markdown(fig, args.horizon, sets, command.strip())
    if args.md is None:
        print(section)
    else:
        files.write_atomic(args.md, recorded(section, command.strip()))
        print(f"wrote {args.md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
