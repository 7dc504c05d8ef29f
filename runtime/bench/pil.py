"""PIL figures for BENCHMARKS.md (issue 23): ``ftsmc pil`` of every controller on the paper's arm,
the UR5 and the Panda, float baked on the Cortex-M4F and double on the Cortex-M7 (runtime
parameters), case 1 over a short horizon: instructions per step (min/mean/max, counted by the
emulator), stack, flash, RAM, the share of a 1/2/5 kHz period at 168 MHz (M4F) and 480 MHz (M7),
and the PIL throughput (control periods per wall second).

``python -m ftsmc.runtime.bench.pil [--horizon S] [--robots arm2pm,ur5,panda]`` prints the
Markdown section; it does not write BENCHMARKS.md.
"""
from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from .. import cli, robot as robot_mod

BUILDS = (("float", "m4f", True), ("double", "m7", False))     # (precision, core, baked)
CLOCKS = {"m4f": 168.0, "m7": 480.0}
RATES_KHZ = (1, 2, 5)
PANDA_GOAL = 10_000          # instructions per step, Panda proposed float baked on the M4F
THROUGHPUT_GOAL = 2_000      # periods per wall second
SECTION = "## Firmware in the loop (ftsmc pil)"


def pil_figures(robots=("arm2pm", "ur5", "panda"), horizon: float = 0.1, progress=None) -> dict:
    """robot -> build key -> controller -> pil.json of one ``ftsmc pil`` run."""
    say = progress or (lambda msg: None)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rob in robots:
            name = None if rob == "arm2pm" else rob
            ids = robot_mod.load(name).controllers
            for precision, core, baked in BUILDS:
                key = f"{precision}_{'baked' if baked else 'runtime'}_{core}"
                for cid in ids:
                    say(f"  pil {rob} {cid} {key} ...")
                    folder = Path(tmp) / f"{rob}_{key}_{cid}"
                    argv = ["pil", "--controller", cid, "--precision", precision, "--core", core,
                            "--clock-mhz", str(CLOCKS[core]), "--set", f"horizon={horizon}", "--no-figures",
                            "--out", str(folder)] + (["--bake"] if baked else []) + (["--robot", name] if name else [])
                    if cli.main(argv) != 0:
                        raise RuntimeError(f"ftsmc {' '.join(argv)} failed")
                    out.setdefault(rob, {}).setdefault(key, {})[cid] = json.loads((folder / "pil.json").read_text())
    return out


def markdown(fig: dict, horizon: float) -> str:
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
    panda = fig.get("panda", {}).get("float_baked_m4f", {}).get("proposed")
    if panda:
        m = panda["instructions"]["mean"]
        lines.append(f"- **Goal**: Panda proposed, float baked on the M4F, <= {PANDA_GOAL:,} instructions per step: "
                     f"mean {m:.0f}, max {panda['instructions']['max']} — "
                     + ("met" if panda["instructions"]["max"] <= PANDA_GOAL else
                        f"NOT met, over by {panda['instructions']['max'] - PANDA_GOAL} ({panda['instructions']['max'] / PANDA_GOAL - 1:.0%})")
                     + " (exact sensing: the difference estimator of SPEC §13 is not in these bundles yet).")
    tp = [p["throughput_periods_per_s"] for b in fig.values() for per in b.values() for p in per.values()]
    lines.append(f"- **Goal**: PIL throughput >= {THROUGHPUT_GOAL:,} periods per wall second: {min(tp):.0f}–{max(tp):.0f} "
                 f"over these runs ({sum(t >= THROUGHPUT_GOAL for t in tp)} of {len(tp)} met), on a shared machine.")
    return f"""{SECTION}

`ftsmc pil` of every controller, case 1, {horizon:g} s at the scenario's h, exact sensing; float with
baked parameters on the Cortex-M4F (QEMU mps2-an386) and double with runtime parameters on the
Cortex-M7 (mps2-an500); produced by `python -m ftsmc.runtime.bench.pil --horizon {horizon:g}`.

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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=0.1, help="seconds per run (default 0.1)")
    ap.add_argument("--robots", default="arm2pm,ur5,panda", help="comma-separated (default arm2pm,ur5,panda)")
    args = ap.parse_args(argv)
    if not args.horizon > 0:
        ap.error(f"--horizon must be > 0 (got {args.horizon})")
    fig = pil_figures(args.robots.split(","), args.horizon, progress=lambda m: print(m, flush=True))
    print(markdown(fig, args.horizon))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
