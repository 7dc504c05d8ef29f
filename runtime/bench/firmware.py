"""Firmware figures of the exported controller on an emulated Cortex-M4F (QEMU mps2-an386) and,
for the URDF robots, Cortex-M7 with its double-precision FPU (QEMU mps2-an500).

Also the pieces the firmware test shares: a recorded closed-loop trajectory (CasADi Functions
from generated/, SPEC §5 "one sample"), a C harness that replays it through ``ftsmc_step`` and
prints the results bit-exactly, and helpers to build a bundle with make and run it.

``python -m ftsmc.runtime.bench.firmware`` prints the Markdown table of :func:`firmware_figures`
and, with ``--write``, puts it into BENCHMARKS.md.
"""
from __future__ import annotations

import argparse
import re
import shutil
import struct
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from .. import build, export, scenario
from .robots import ROBOTS

CLOCK_MHZ = 168.0          # STM32F4-class Cortex-M4F
M7_CLOCK_MHZ = 216.0       # STM32F7-class Cortex-M7 (fpv5-d16 double-precision FPU)
CORES = {"m4f": "mps2-an386", "m7": "mps2-an500"}      # bundle Makefile CORE -> QEMU machine
BENCH_SAMPLES = 50         # steps traced per configuration
QEMU_OPTIONS = ["-nographic", "-semihosting-config", "enable=on,target=native"]


def qemu(core: str = "m4f") -> list[str]:
    """The QEMU command line of a core's board (semihosting console)."""
    return ["qemu-system-arm", "-M", CORES[core]] + QEMU_OPTIONS
ARM_TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "qemu-system-arm")
SECTION = "## Firmware (Cortex-M4F, QEMU mps2-an386)"


def missing_tools(arm: bool = True) -> list[str]:
    """Programs needed to build (and, with ``arm``, to emulate) the firmware that are not on PATH."""
    need = ("make", "gcc") + (ARM_TOOLS if arm else ())
    missing = [t for t in need if shutil.which(t) is None]
    if arm and "arm-none-eabi-gcc" not in missing:
        lib = subprocess.run(["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
                              "-mfloat-abi=hard", "-print-file-name=libc_nano.a"],
                             capture_output=True, text=True).stdout.strip()
        if not Path(lib).is_absolute():
            missing.append("newlib-nano for arm-none-eabi")
    return missing


# --- recorded closed loop ----------------------------------------------------------------------
def record_trajectory(n: int = 400, controller: str = "proposed", case: int = 1,
                      scenario_path=None, robot: str | None = None, overrides=()) -> dict:
    """The first ``n`` samples of the closed loop of SPEC §5 from initial ``case`` (1-based).

    Runs :func:`ftsmc.runtime.simulate.run_python` (generated step and ``dynamics_forward``
    CasADi Functions, true plant with friction and tau_d, RK4 with tau held) and records every
    call of the step. Returns the controller inputs (q, dq, qd, dqd, ddqd: n x nq), its outputs
    (tau, s, d_hat), q0, dq0 and the parameter vector p.
    """
    from dataclasses import replace

    from .. import simulate
    prob = replace(simulate.problem(scenario.load(scenario_path, overrides, robot=robot), controller, case), n_steps=n)
    f = prob.robot.casadi(f"{controller}_step")
    keys = ("q", "dq", "qd", "dqd", "ddqd", "tau", "s", "d_hat")
    out = {k: [] for k in keys}

    def step(*args):
        res = [np.asarray(v.full(), float).ravel() for v in f(*args)]
        for k, v in zip(keys, [np.array(a, float) for a in args[:5]] + [res[0], res[2], res[3]]):
            out[k].append(v)
        return res

    simulate.run_python(prob, step=step)
    rec = {k: np.array(v) for k, v in out.items()}
    rec.update(q0=prob.q0.copy(), dq0=prob.dq0.copy(), p=prob.p_ctrl.copy(), h=prob.h, tau_max=prob.tau_max.copy(),
               model=prob.model)
    return rec


# --- C harness ---------------------------------------------------------------------------------
_NONFINITE = (("nan_q", 0, "(ftsmc_real)NAN"), ("inf_dq", 1, "(ftsmc_real)INFINITY"),
              ("minus_inf_qd", 2, "-(ftsmc_real)INFINITY"), ("nan_ddqd", 4, "(ftsmc_real)NAN"),
              ("overflow_dq", 1, "HUGE_INPUT"))


def _c_array(name: str, rows: np.ndarray, precision: str) -> str:
    """A static const ftsmc_real array with exact hexadecimal literals (C99)."""
    if precision == "float":
        lit = lambda v: float(np.float32(v)).hex() + "f"   # noqa: E731
    else:
        lit = lambda v: float(v).hex()                     # noqa: E731
    rows = np.atleast_2d(rows)
    body = ",\n".join("    {" + ", ".join(lit(v) for v in r) + "}" for r in rows)
    return f"static const ftsmc_real {name}[{len(rows)}][FTSMC_NQ] = {{\n{body}\n}};\n"


def harness_c(traj: dict, precision: str, n: int | None = None, nonfinite: bool = True) -> str:
    """C program replaying ``traj`` through ftsmc_step; one line per sample (hex of the bytes).

    Lines: ``S rc tau.. s.. d_hat..`` per sample; ``N label rc tau_zero state_same`` per
    non-finite case; ``END``. Built with -DHARNESS_NULL it is the same program without the
    controller (the baseline of the linked-size figures).
    """
    n = len(traj["q"]) if n is None else n
    arrays = "".join(_c_array(k.upper(), traj[k][:n], precision) for k in ("q", "dq", "qd", "dqd", "ddqd"))
    arrays += _c_array("Q0", traj["q0"], precision) + _c_array("DQ0", traj["dq0"], precision)
    checks = "".join(f'    nonfinite("{lab}", {which}, {val});\n' for lab, which, val in _NONFINITE)
    return f"""/* Firmware test harness written by ftsmc.runtime.bench.firmware: replays a recorded
 * closed-loop trajectory ({n} samples) through ftsmc_step. */
#include <math.h>
#include <string.h>

#include "board.h"
#include "ftsmc.h"

#define N_SAMPLES {n}
#if FTSMC_PRECISION_FLOAT
#define HUGE_INPUT 1e30f
#else
#define HUGE_INPUT 1e300
#endif

{arrays}
static const ftsmc_real params[FTSMC_NPARAMS] = FTSMC_DEFAULT_PARAMS;

#ifdef HARNESS_NULL
static ftsmc_real null_out[FTSMC_NQ];
static int null_step(const ftsmc_real *q, const ftsmc_real *dq, const ftsmc_real *qd,
                     const ftsmc_real *dqd, const ftsmc_real *ddqd, ftsmc_real *tau)
{{
    int i;
    for (i = 0; i < FTSMC_NQ; ++i) {{
        tau[i] = q[i] + dq[i] + qd[i] + dqd[i] + ddqd[i];
    }}
    return 0;
}}
#define ftsmc_init(c, p, q0, dq0) ((void)(p), (void)(q0), (void)(dq0))
#define ftsmc_step(c, q, dq, qd, dqd, ddqd, tau) null_step(q, dq, qd, dqd, ddqd, tau)
#define ftsmc_last_s(c) null_out
#define ftsmc_last_d_hat(c) null_out
#else
static ftsmc_t ctrl;
#endif

static void put_real(ftsmc_real v)
{{
    static const char hex[] = "0123456789abcdef";
    unsigned char b[sizeof v];
    char out[2 * sizeof v + 2];
    unsigned i;
    memcpy(b, &v, sizeof v);
    out[0] = ' ';
    for (i = 0; i < sizeof v; ++i) {{
        out[1 + 2 * i] = hex[b[i] >> 4];
        out[2 + 2 * i] = hex[b[i] & 15];
    }}
    out[1 + 2 * sizeof v] = '\\0';
    board_puts(out);
}}

static void put_int(int v)
{{
    char out[4] = {{' ', '0', '\\0', '\\0'}};
    if (v < 0 || v > 9) {{
        out[1] = '?';
    }} else {{
        out[1] = (char)('0' + v);
    }}
    board_puts(out);
}}

static void put_vec(const ftsmc_real *v)
{{
    int i;
    for (i = 0; i < FTSMC_NQ; ++i) {{
        put_real(v[i]);
    }}
}}

#if !defined(HARNESS_NULL) && {int(nonfinite)}
/* One step with input `which` (0 q, 1 dq, 2 qd, 3 dqd, 4 ddqd) entry 0 replaced by `bad`. */
static void nonfinite(const char *label, int which, ftsmc_real bad)
{{
    ftsmc_real in[5][FTSMC_NQ], tau[FTSMC_NQ], x[sizeof ctrl.x / sizeof ctrl.x[0]];
    ftsmc_real s[FTSMC_NQ], d[FTSMC_NQ];
    int i, rc, tau_zero = 1;
    memcpy(in[0], Q[N_SAMPLES - 1], sizeof in[0]);
    memcpy(in[1], DQ[N_SAMPLES - 1], sizeof in[1]);
    memcpy(in[2], QD[N_SAMPLES - 1], sizeof in[2]);
    memcpy(in[3], DQD[N_SAMPLES - 1], sizeof in[3]);
    memcpy(in[4], DDQD[N_SAMPLES - 1], sizeof in[4]);
    in[which][0] = bad;
    memcpy(x, ctrl.x, sizeof x);
    memcpy(s, ctrl.s, sizeof s);
    memcpy(d, ctrl.d_hat, sizeof d);
    for (i = 0; i < FTSMC_NQ; ++i) {{
        tau[i] = 123;
    }}
    rc = ftsmc_step(&ctrl, in[0], in[1], in[2], in[3], in[4], tau);
    for (i = 0; i < FTSMC_NQ; ++i) {{
        tau_zero = tau_zero && tau[i] == 0;
    }}
    board_puts("N ");
    board_puts(label);
    put_int(rc);
    put_int(tau_zero);
    put_int(memcmp(x, ctrl.x, sizeof x) == 0 && memcmp(s, ctrl.s, sizeof s) == 0 &&
            memcmp(d, ctrl.d_hat, sizeof d) == 0);
    board_puts("\\n");
}}
#endif

int main(void)
{{
    ftsmc_real tau[FTSMC_NQ];
    int i, rc;
    ftsmc_init(&ctrl, params, Q0[0], DQ0[0]);
    for (i = 0; i < N_SAMPLES; ++i) {{
        rc = ftsmc_step(&ctrl, Q[i], DQ[i], QD[i], DQD[i], DDQD[i], tau);
        board_puts("S");
        put_int(rc);
        put_vec(tau);
        put_vec(ftsmc_last_s(&ctrl));
        put_vec(ftsmc_last_d_hat(&ctrl));
        board_puts("\\n");
    }}
#if !defined(HARNESS_NULL) && {int(nonfinite)}
{checks}#endif
    board_puts("END\\n");
    return 0;
}}
"""


def parse_output(text: str, precision: str) -> dict:
    """The harness's lines -> {"rc", "tau", "s", "d_hat": arrays, "nonfinite": {label: (rc, tau_zero, state_same)}}."""
    fmt = "<f" if precision == "float" else "<d"
    if "END" not in text.split():
        raise RuntimeError(f"harness output incomplete:\n{text[-2000:]}")
    rc, vals, nonfinite = [], [], {}
    for line in text.splitlines():
        parts = line.split()
        if parts and parts[0] == "S":
            rc.append(int(parts[1]))
            vals.append([struct.unpack(fmt, bytes.fromhex(h))[0] for h in parts[2:]])
        elif parts and parts[0] == "N":
            nonfinite[parts[1]] = tuple(int(v) for v in parts[2:5])
    v = np.array(vals)
    nq = v.shape[1] // 3
    return {"rc": np.array(rc), "tau": v[:, :nq], "s": v[:, nq:2 * nq], "d_hat": v[:, 2 * nq:],
            "nonfinite": nonfinite}


# --- build and run -----------------------------------------------------------------------------
def make(bundle: Path, target: str, main: Path, build: str, extra_cflags: str = "-Werror",
         core: str = "m4f", extra_src: str = "") -> subprocess.CompletedProcess:
    """``make target`` in the bundle with MAIN, BUILD, CORE (and EXTRA_SRC); raises with the
    compiler output on failure."""
    cmd = ["make", "-C", str(bundle), target, f"MAIN={main}", f"BUILD={build}", f"EXTRA_CFLAGS={extra_cflags}",
           f"CORE={core}"] + ([f"EXTRA_SRC={extra_src}"] if extra_src else [])
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return proc


def host_exe(bundle: Path, build: str) -> Path:
    return Path(bundle) / build / "host" / "ftsmc_example"


def arm_elf(bundle: Path, build: str) -> Path:
    return Path(bundle) / build / "arm" / "ftsmc_example.elf"


def run_host(bundle: Path, build: str) -> str:
    return subprocess.run([str(host_exe(bundle, build))], capture_output=True, text=True,
                          check=True, timeout=60).stdout


def run_qemu(elf: Path, timeout: float = 120, core: str = "m4f") -> str:
    """Run the firmware; QEMU 7.2 writes the semihosting console (SYS_WRITE0) to stderr."""
    proc = subprocess.run(qemu(core) + ["-kernel", str(elf)], capture_output=True, text=True,
                          stdin=subprocess.DEVNULL, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"QEMU exited with {proc.returncode}:\n{proc.stderr[-2000:]}")
    return proc.stderr + proc.stdout


def symbols(elf: Path) -> dict[str, int]:
    """Defined and undefined symbols of an ELF or object (name -> address, Thumb bit cleared)."""
    out = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    syms = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3:
            syms[parts[2]] = int(parts[0], 16) & ~1
        elif len(parts) == 2:
            syms[parts[1]] = -1
    return syms


_DOUBLE_MATH = re.compile(r"^(__aeabi_(d\w+|[filu]+2d|f2d)|__\w*df\d?|(sin|cos|tan|asin|acos|atan|atan2|sinh|"
                          r"cosh|tanh|exp|log|sqrt|pow|fabs|floor|ceil|fmin|fmax|fmod|erf|copysign|hypot)|"
                          r"__(ieee754|kernel)_(?!\w+f$)\w+)$")


def double_math_symbols(elf: Path) -> list[str]:
    """Double-precision math or soft-double helpers among the symbols (none in a float build)."""
    return sorted(s for s in symbols(elf) if _DOUBLE_MATH.match(s))


def heap_symbols(elf: Path) -> list[str]:
    return sorted(s for s in symbols(elf) if re.match(r"^_?(malloc|calloc|realloc|free|_sbrk|sbrk)(_r)?$", s))


def size_berkeley(path: Path) -> tuple[int, int, int]:
    """text, data, bss of an ELF or object (arm-none-eabi-size)."""
    out = subprocess.run(["arm-none-eabi-size", str(path)], capture_output=True, text=True, check=True).stdout
    text, data, bss = out.splitlines()[1].split()[:3]
    return int(text), int(data), int(bss)


def count_step_instructions(elf: Path, timeout: float = 600, core: str = "m4f") -> list[int]:
    """Exact guest instructions of each ftsmc_step call, from QEMU's execution trace.

    ``-singlestep`` makes every translation block one instruction and ``-d nochain,exec`` logs
    every block executed, so the trace is the executed instruction stream. A call is counted from
    the first instruction of ftsmc_step (inclusive) to the instruction after its ``bl`` (exclusive),
    so it includes everything ftsmc_step calls (generated code, libm, soft-float helpers).
    """
    entry = symbols(elf)["ftsmc_step"]
    cmd = qemu(core) + ["-kernel", str(elf), "-singlestep", "-d", "nochain,exec", "-D", "/dev/stdout"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            stdin=subprocess.DEVNULL, text=True)
    counts, counting, n, ret, prev = [], False, 0, -1, -1
    try:
        for line in proc.stdout:
            if not line.startswith("Trace"):
                continue
            pc = int(line.split("[", 1)[1].split("/", 2)[1], 16)
            if counting:
                if pc == ret:
                    counts.append(n)
                    counting = False
                else:
                    n += 1
            elif pc == entry:
                counting, n, ret = True, 1, prev + 4    # returns after the 32-bit Thumb-2 BL
            prev = pc
        proc.wait(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
    if counting or not counts:
        raise RuntimeError("could not delimit ftsmc_step calls in the QEMU trace")
    return counts


# --- figures -----------------------------------------------------------------------------------
def _variant(traj: dict, work: Path, precision: str, baked: bool, samples: int, say,
             robot: str | None = None, core: str = "m4f") -> dict:
    bundle = export.export_bundle(work / f"{robot or 'arm2pm'}_{precision}_{'baked' if baked else 'runtime'}_{core}",
                                  "proposed", precision, baked, robot=robot)
    main = bundle / "bench_harness.c"
    main.write_text(harness_c(traj, precision, n=samples, nonfinite=False))
    make(bundle, "arm", main, "build/fw", core=core)
    make(bundle, "arm", main, "build/null", "-Werror -DHARNESS_NULL", core=core)
    elf, null = arm_elf(bundle, "build/fw"), arm_elf(bundle, "build/null")
    full, base = size_berkeley(elf), size_berkeley(null)
    step_sym = next(p for p in (bundle / "src").glob("*_step*.c"))
    obj = bundle / "build" / "fw" / "arm" / (step_sym.stem + ".o")
    say(f"  tracing {samples} steps ({robot or 'arm2pm'}, {precision}, {'baked' if baked else 'runtime'} "
        f"parameters, {core}) ...")
    counts = count_step_instructions(elf, core=core)
    mean = float(np.mean(counts))
    clock = M7_CLOCK_MHZ if core == "m7" else CLOCK_MHZ
    return {"text": full[0] - base[0], "data": full[1] - base[1], "bss": full[2] - base[2],
            "step_object_text": size_berkeley(obj)[0], "firmware_text": full[0],
            "instructions_per_step": round(mean, 1), "instructions_min": int(min(counts)),
            "instructions_max": int(max(counts)), "steps_traced": len(counts),
            "double_math_symbols": len(double_math_symbols(elf)), "heap_symbols": len(heap_symbols(elf)),
            "soft_double_symbols": len([x for x in symbols(elf) if x.startswith("__aeabi_d")]),
            "core": core, "clock_mhz": clock, "us_per_step": round(mean / clock, 2)}


def robot_figures(samples: int = BENCH_SAMPLES, progress=None, robots=ROBOTS) -> dict:
    """The proposed controller of each URDF robot: float on the Cortex-M4F and double on the
    Cortex-M7, runtime and baked parameters, over the first ``samples`` samples of case 1 of the
    robot's default scenario (its URDF torque limits in the bundle). robot -> build -> figures."""
    say = progress or (lambda msg: None)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for robot in robots:
            traj = record_trajectory(samples, robot=robot)
            out[robot] = {f"{precision}_{'baked' if baked else 'runtime'}_{core}": _variant(
                traj, Path(tmp), precision, baked, samples, say, robot, core)
                for precision, core in (("float", "m4f"), ("double", "m7")) for baked in (False, True)}
    return out


def firmware_figures(samples: int = BENCH_SAMPLES, progress=None) -> dict:
    """Code size, exact instructions per step and a time lower bound for the proposed controller.

    Keys ``float_runtime``, ``float_baked``, ``double_runtime``, ``double_baked``; each holds
    text/data/bss (bytes the controller adds to the linked firmware, libm included),
    ``step_object_text``, ``instructions_per_step`` (mean over the first ``samples`` samples of
    case 1), min/max, and ``us_per_step`` = instructions / ``clock_mhz`` (168 MHz on the M4F), a
    lower bound at one cycle per instruction; key ``robots``: :func:`robot_figures` of the URDF robots that are
    generated. Requires arm-none-eabi-gcc and qemu-system-arm.
    """
    say = progress or (lambda msg: None)
    missing = missing_tools()
    if missing:
        raise RuntimeError(f"firmware figures need {', '.join(missing)} on PATH")
    traj = record_trajectory(samples)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for precision in ("float", "double"):
            for baked in (False, True):
                out[f"{precision}_{'baked' if baked else 'runtime'}"] = _variant(
                    traj, Path(tmp), precision, baked, samples, say)
    robots = [r for r in ROBOTS if r in build.manifest()["models"]]
    if robots:
        out["robots"] = robot_figures(samples, say, robots)
    return out


def markdown(fig: dict) -> str:
    """The BENCHMARKS.md section (self-contained: says how it was produced)."""
    rows = ["| build | text (B) | data (B) | bss (B) | step object text (B) | instructions/step (min–max) | µs/step at 168 MHz (≥) |",
            "|---|---:|---:|---:|---:|---:|---:|"]
    for key, f in ((k, v) for k, v in fig.items() if k != "robots"):
        prec, kind = key.split("_")
        rows.append(f"| {prec}, {kind} parameters | {f['text']} | {f['data']} | {f['bss']} | "
                    f"{f['step_object_text']} | {f['instructions_per_step']:.0f} ({f['instructions_min']}–"
                    f"{f['instructions_max']}) | {f['us_per_step']:.1f} |")
    n = next(iter(fig.values()))["steps_traced"]
    h_us = scenario.load().h * 1e6
    share = {k: f["us_per_step"] / h_us for k, f in fig.items() if k != "robots"}
    budget = "; ".join(f"{k.replace('_', ', ')} {v:.0%}" for k, v in share.items())
    over = [k.replace("_", ", ") for k, v in share.items() if v > 1]
    verdict = (f"Over budget even at this bound: {'; '.join(over)}." if over else
               "All builds fit at this bound.")
    return f"""{SECTION}

Controller `proposed` (arm2pm), exported with `ftsmc export [--precision double] [--bake]`,
built by the bundle's Makefile with arm-none-eabi-gcc `-O2 -mcpu=cortex-m4 -mthumb
-mfpu=fpv4-sp-d16 -mfloat-abi=hard`, newlib-nano libm, `--gc-sections`; produced by
`python -m ftsmc.runtime.bench.firmware --write` (`firmware_figures()`).

{chr(10).join(rows)}

- **text/data/bss**: what the controller adds to the linked firmware: the ELF of a harness that
  calls `ftsmc_init`/`ftsmc_step` minus the same harness without the controller
  (`arm-none-eabi-size`). It includes the runtime `ftsmc.c`, the init function and the libm
  routines the step pulls in; bss is mostly `ftsmc_t`. *step object text* is the generated step's
  object file alone (before `--gc-sections`).
- **instructions/step**: exact count of guest instructions executed inside `ftsmc_step`
  (everything it calls included), mean over the first {n} samples of the recorded closed loop of
  case 1 (the transient, SPEC §5), from QEMU's execution trace (`-singlestep -d nochain,exec`:
  one instruction per translation block, every block logged). No TCG plugin ships with Debian's
  QEMU 7.2.
- **µs/step**: instructions / 168 MHz, i.e. a **lower bound** assuming one cycle per instruction.
  A real Cortex-M4F takes more: loads 2 cycles, taken branches 2–4, `VDIV`/`VSQRT` 14, plus flash
  wait states not hidden by the cache (a guess of 1.3–2× this figure, not measured: QEMU does
  not model cycles).
- **Budget** at the default sample time h = {h_us:.0f} µs (lower bound of the share of h):
  {budget}. {verdict}
- data: newlib's `impure_data`/`_impure_ptr` (reentrancy structure, for libm's `errno`).
- The double builds run double math in software on the single-precision FPU (`__aeabi_d*`);
  the float builds call only float math (checked by `tests/test_firmware.py` on the linked ELF).
""" + _robots_markdown(fig.get("robots"), h_us)


PANDA_GOAL = 10_000        # guest instructions of the baked float step of the Panda on the M4F (issue 10)


def _robots_markdown(robots: dict | None, h_us: float) -> str:
    """The robots' table of the firmware section (issue 10)."""
    if not robots:
        return ""
    rows = ["| robot | build | core | text (B) | data (B) | bss (B) | step object text (B) | instructions/step (min–max) | µs/step at clock (≥) | soft-double helpers |",
            "|---|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for robot, builds in robots.items():
        for key, f in builds.items():
            prec, kind, core = key.split("_")
            rows.append(f"| {robot} | {prec}, {kind} parameters | {'Cortex-M7' if core == 'm7' else 'Cortex-M4F'} | "
                        f"{f['text']} | {f['data']} | {f['bss']} | {f['step_object_text']} | "
                        f"{f['instructions_per_step']:.0f} ({f['instructions_min']}–{f['instructions_max']}) | "
                        f"{f['us_per_step']:.1f} at {f['clock_mhz']:.0f} MHz | {f['soft_double_symbols']} |")
    lines = []
    panda = robots.get("panda", {}).get("float_baked_m4f")
    if panda:
        met = panda["instructions_per_step"] <= PANDA_GOAL
        lines.append(f"- **Goal** (issue 10): the Panda's baked float step on the M4F <= {PANDA_GOAL:,} instructions: "
                     f"{panda['instructions_per_step']:.0f} (max {panda['instructions_max']}), "
                     f"{'met' if met else 'NOT met'}; {panda['us_per_step']:.1f} µs at 168 MHz = "
                     f"{panda['us_per_step'] / h_us:.0%} of h = {h_us:.0f} µs (lower bound).")
    m7 = robots.get("panda", {}).get("double_runtime_m7")
    if m7:
        ok = m7["us_per_step"] <= h_us
        lines.append(f"- **Goal**: a double build of the Panda on the Cortex-M7 within h = {h_us:.0f} µs at "
                     f"{M7_CLOCK_MHZ:.0f} MHz (an STM32F7-class clock): runtime parameters {m7['instructions_per_step']:.0f} "
                     f"instructions = {m7['us_per_step']:.1f} µs ({m7['us_per_step'] / h_us:.0%} of h, lower bound at one "
                     f"instruction per cycle), {'met' if ok else 'NOT met'}.")
    return f"""
### URDF robots: UR5 (6 joints) and Panda (7 joints)

Controller `proposed` of each robot, exported with `ftsmc export --robot NAME [--precision
double] [--bake]` (the robot's default scenario, its URDF torque limits in `FTSMC_TAU_MAX`), float
on the Cortex-M4F (`make arm`, QEMU mps2-an386) and double on the Cortex-M7 with its
double-precision FPU (`make arm CORE=m7`: `-mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard`,
QEMU mps2-an500); instructions counted as above over the first {next(iter(next(iter(robots.values())).values()))['steps_traced']}
samples of case 1 of the robot's closed loop. Clocks: 168 MHz for the M4F, {M7_CLOCK_MHZ:.0f} MHz for the M7.

{chr(10).join(rows)}

{chr(10).join(lines)}
- soft-double helpers: `__aeabi_d*` symbols linked (0: every double operation is an FPU instruction).
"""


def write_benchmarks(section: str, path: Path = Path("BENCHMARKS.md")) -> None:
    """Replace (or append) the firmware section of BENCHMARKS.md, leaving other sections alone."""
    text = path.read_text() if path.exists() else "# Benchmarks\n"
    pattern = re.compile(rf"^{re.escape(SECTION)}\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(lambda m: section.rstrip() + "\n\n", text).rstrip() + "\n"
    else:
        text = text.rstrip() + "\n\n" + section.rstrip() + "\n"
    path.write_text(text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=BENCH_SAMPLES, help="steps traced per build")
    ap.add_argument("--write", nargs="?", const="BENCHMARKS.md", default=None,
                    help="also write the section into this Markdown file (default BENCHMARKS.md)")
    args = ap.parse_args(argv)
    if args.samples < 1:
        ap.error(f"--samples must be >= 1 (got {args.samples})")
    section = markdown(firmware_figures(args.samples, progress=lambda m: print(m, flush=True)))
    print(section)
    if args.write:
        write_benchmarks(section, Path(args.write))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
