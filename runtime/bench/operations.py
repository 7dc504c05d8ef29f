"""Group 9 of ``ftsmc bench`` (issue 26): what the generated dynamics cost in operations and code.

Per generated function: CasADi's ``n_instructions`` and a count of its algorithm by kind (read
from ``instruction_id``: mul/add, div, sqrt, trig, other arithmetic, and the data moves — inputs,
outputs, constants — which cost no arithmetic), and the size of the machine code ``gcc -O2``
makes of its double C (the object file's ``.text``). Operation counts depend on the formulation
only, not on the machine or its load, so they are the figures to compare formulations by; the
``.text`` size says whether a function fits an instruction cache.
"""
from __future__ import annotations

import re
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from ..build import BuildError, compiler
from .harness import Skip, not_measured
from .robot_functions import entry_of, key, names, robot_of, source_of

_OPS = {"muladd": ("ADD", "SUB", "MUL", "NEG", "SQ", "TWICE", "FMA"),
        "div": ("DIV", "INV"),
        "sqrt": ("SQRT",),
        "trig": ("SIN", "COS", "TAN", "ASIN", "ACOS", "ATAN", "ATAN2"),
        "data": ("INPUT", "OUTPUT", "CONST", "PARAMETER", "ASSIGN")}
KIND_OF = {getattr(ca, f"OP_{op}"): kind for kind, ops in _OPS.items() for op in ops if hasattr(ca, f"OP_{op}")}
COUNT_KINDS = ("muladd", "div", "sqrt", "trig", "other", "data")
FUNCTIONS = ("baked_forward", "baked_dforward", "baked_inverse", "baked_dinverse",
             "dynamics_forward", "dynamics_dforward", "dynamics_inverse", "dynamics_dinverse")


def operation_counts(f: ca.Function) -> dict:
    """``{"n_instructions", "muladd", "div", "sqrt", "trig", "other", "data", "arithmetic"}`` of an
    SX Function's algorithm (``other``: any arithmetic not in the named kinds, e.g. tanh;
    ``arithmetic``: all but ``data``)."""
    if not f.is_a("SXFunction"):
        raise ValueError(f"operation_counts: {f.name()} must be an SX Function (is {f.class_name()})")
    n = int(f.n_instructions())
    out = dict.fromkeys(COUNT_KINDS, 0)
    for k in range(n):
        out[KIND_OF.get(f.instruction_id(k), "other")] += 1
    return {"n_instructions": n, **out, "arithmetic": n - out["data"]}


def code_size(c_file: Path, cc: str | None = None) -> dict:
    """``{"text", "data"}`` bytes of the object file ``cc -O2 -c`` makes of ``c_file`` (``data``:
    .rodata and .data, where the constants go); BuildError when it does not compile or no
    ``size`` tool reads it."""
    cc = cc or compiler()
    with tempfile.TemporaryDirectory(prefix="ftsmc-size-") as tmp:
        obj = Path(tmp) / "f.o"
        proc = subprocess.run([cc, "-std=c99", "-O2", "-c", str(c_file), "-o", str(obj)], capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"compiling {c_file} failed:\n{proc.stderr.strip()}")
        try:
            sz = subprocess.run(["size", "-A", str(obj)], capture_output=True, text=True)
        except FileNotFoundError:
            raise BuildError("no 'size' tool (binutils) to read the object file's sections") from None
        if sz.returncode != 0:
            raise BuildError(f"size -A {obj} failed: {sz.stderr.strip()}")
    sections = {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\.\S+)\s+(\d+)\s+\d+\s*$", sz.stdout, re.M)}
    data = sum(v for s, v in sections.items() if s.startswith((".rodata", ".data")))
    return {"text": sections.get(".text", 0), "data": data}


def function_figures(robot, kind: str) -> dict:
    """Operation counts and code size of ``<robot>_<kind>`` (not_measured when it is absent)."""
    e = entry_of(robot, kind)
    if e is None:
        return not_measured(f"no {robot_of(robot).name}_{kind} in its manifest")
    f = robot_of(robot).folder.casadi(f"{robot_of(robot).name}_{kind}")
    out = operation_counts(f)
    try:
        out["code"] = code_size(source_of(robot, e))
    except BuildError as err:
        out["code"] = not_measured(str(err).splitlines()[0])
    return out


def bench_operations(robots=(), kinds=FUNCTIONS) -> dict:
    """``ops``: {robot: {kind: figures}} for the shipped robots and ``robots``."""
    res = {}
    for robot in names(robots):
        try:
            res[key(robot)] = {k: function_figures(robot, k) for k in kinds}
        except (Skip, BuildError, OSError, ValueError, KeyError) as e:
            res[key(robot)] = not_measured(str(e).splitlines()[0])
    return res


def section(ops: dict) -> list[str]:
    """``## 9. Operation counts and code size`` of BENCHMARKS.md."""
    L = ["## 9. Operation counts and code size (issue 26)", "",
         "Per generated function: CasADi instructions, of which arithmetic by kind (mul/add/sub/neg, div, sqrt, "
         "sin/cos/..., other: tanh), and the `.text` bytes of `gcc -O2 -c` of its double C. Independent of "
         "the machine and its load (`runtime/bench/operations.py`).", "",
         "| robot | function | instructions | arithmetic | mul/add | div | sqrt | trig | other | .text bytes |",
         "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r, funcs in ops.items():
        if "not_measured" in funcs:
            L.append(f"| {r} | – | not measured: {funcs['not_measured']} |" + " |" * 7)
            continue
        for kind, c in funcs.items():
            if "not_measured" in c:
                continue
            text = f"{c['code']['text']:,}" if "text" in c.get("code", {}) else "–"
            L.append(f"| {r} | {kind} | {c['n_instructions']:,} | {c['arithmetic']:,} | {c['muladd']:,} | "
                     f"{c['div']:,} | {c['sqrt']:,} | {c['trig']:,} | {c['other']:,} | {text} |")
    return L + [""]


def main() -> None:
    """Print the table (``python -m ftsmc.runtime.bench.operations``): cheap, no timing."""
    print("\n".join(section(bench_operations())))


if __name__ == "__main__":
    main()
