"""CasADi's C output as ftsmc ships it: options and the fixes its raw output needs.

Shared by ``derive-all`` (generated/) and ``ftsmc export --bake`` so both emit the same C.
SymPy-free: it only knows CasADi Functions and C text.
"""
from __future__ import annotations

import re
import tempfile
from pathlib import Path

import casadi as ca

FLOAT_SUFFIX = "_f32"
_MATH = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "log",
         "sqrt", "pow", "fabs", "floor", "ceil", "fmin", "fmax", "fmod", "erf", "copysign")
_MATH_CALL = re.compile(r"(?<![\w.])(" + "|".join(_MATH) + r")\(")
_LITERAL = re.compile(r"(?<![\w.])(\d+\.\d*(?:e[+-]?\d+)?|\d+e[+-]?\d+)(?![\w.])")
_BODY = "static int casadi_f0(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem) {\n"
_RELEASE = re.compile(r"void \w+_release\(int mem\) \{\n")
_UNUSED = "  (void)arg; (void)res; (void)iw; (void)w; (void)mem;\n"
_READ = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")


def specialize_powers(f: ca.Function) -> ca.Function:
    """``f`` with every power by a constant k or k + 1/2 (k >= 0) as products and one sqrt.

    After ``--bake`` folds the gains in, sig^b(x) = sign(x) pow(|x|, 1.5) becomes |x| sqrt(|x|):
    a pow call costs a few hundred instructions on a Cortex-M4F, sqrt is one FPU instruction.
    The rewrite replays f's SX algorithm; every other operation is kept as it is."""
    ins = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    outs = [ca.SX(f.sparsity_out(i)) for i in range(f.n_out())]
    w, const = {}, {}
    for k in range(f.n_instructions()):
        op, i, o = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_OUTPUT:
            outs[o[0]].nz[o[1]] = w[i[0]]
            continue
        c = const.get(i[1]) if len(i) > 1 else None
        const.pop(o[0], None)                        # work slots are reused
        if op == ca.OP_INPUT:
            w[o[0]] = ins[i[0]].nz[i[1]]
        elif op == ca.OP_CONST:
            w[o[0]] = ca.SX(f.instruction_constant(k))
            const[o[0]] = f.instruction_constant(k)
        elif op in (ca.OP_POW, ca.OP_CONSTPOW) and c is not None and c > 0 and (2 * c) % 1 == 0:
            x, whole = w[i[0]], int(c)
            r = ca.constpow(x, whole) if whole > 1 else (x if whole == 1 else None)
            w[o[0]] = r if c == whole else (ca.sqrt(x) if r is None else r * ca.sqrt(x))
        elif len(i) == 1:
            w[o[0]] = ca.SX.unary(op, w[i[0]])
        else:
            w[o[0]] = ca.SX.binary(op, w[i[0]], w[i[1]])
    return ca.Function(f.name(), ins, outs, f.name_in(), f.name_out(), {"cse": True})


def single_precision(text: str) -> str:
    """CasADi's casadi_real=float output still calls double math and writes double literals
    (STYLE.md trap: ~20x the instructions on a Cortex-M4F); rename the calls to their float
    forms and suffix the literals."""
    text = _MATH_CALL.sub(lambda m: m.group(1) + "f(", text)
    return _LITERAL.sub(lambda m: m.group(1) + "f", text)


def branch_free_inputs(body: str) -> str:
    """``body`` (the text after CasADi's function head) with each input entry read as
    ``in<k>[j]`` from one pointer per input, set once at the top, for CasADi's
    ``arg[k]? arg[k][j] : 0`` at every read. The meaning is kept (a NULL input reads as zeros),
    but the branches go: gcc -O2 threads jumps over the repeated tests of the same pointers and
    duplicates code between them, which splits sin/cos pairs it would otherwise fuse into one
    ``sincos`` (three of the UR5 inverse's five pairs) and slows inverse dynamics by up to a
    quarter (docs/benchmarks.md, item 6)."""
    reads: dict[int, int] = {}
    for m in _READ.finditer(body):
        k, j = int(m.group(1)), int(m.group(2))
        reads[k] = max(reads.get(k, 0), j + 1)
    if not reads:
        return body
    head = [f"  static const casadi_real ftsmc_zeros[{max(reads.values())}] = {{0}};\n"]
    head += [f"  const casadi_real* in{k} = arg[{k}] ? arg[{k}] : ftsmc_zeros;\n" for k in sorted(reads)]
    return "".join(head) + _READ.sub(lambda m: f"in{m.group(1)}[{m.group(2)}]", body)


def generate(f: ca.Function, precision: str, note: str) -> tuple[str, str]:
    """C source and header of ``f`` (casadi_int int; casadi_real double or float), ``note`` on top."""
    if precision not in ("double", "float"):
        raise ValueError(f"precision must be double or float (got {precision!r})")
    opts = {"with_header": True, "casadi_int": "int", "casadi_real": precision}
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f.name() + ".c", opts)
        cg.add(f)
        cg.generate(tmp + "/")
        c = Path(tmp, f.name() + ".c").read_text()
        h = Path(tmp, f.name() + ".h").read_text()
    if c.count(_BODY) != 1:
        raise RuntimeError(f"{f.name()}: unexpected CasADi output (function body not found)")
    # -Wextra: CasADi passes work pointers and memory ids a function may not use
    head, body = c.split(_BODY)
    c = head + _BODY + _UNUSED + branch_free_inputs(body)
    c = _RELEASE.sub(lambda m: m.group(0) + "  (void)mem;\n", c)
    if precision == "float":
        c = single_precision(c)
    return note + c, note + h


def work_sizes(header: str, symbol: str) -> dict[str, int]:
    """The ``<symbol>_SZ_ARG/RES/IW/W`` macros of a generated header: the work arrays the C needs
    (smaller than the CasADi Function's own sz_w, since the C uses local variables)."""
    out = {}
    for key in ("ARG", "RES", "IW", "W"):
        m = re.search(rf"#define {re.escape(symbol)}_SZ_{key} (\d+)", header)
        if not m:
            raise RuntimeError(f"{symbol}: header has no {symbol}_SZ_{key}")
        out[key] = int(m.group(1))
    return out
