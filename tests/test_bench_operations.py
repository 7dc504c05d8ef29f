"""Issue 26 item 2: operation counts by kind and code size of generated functions."""
import casadi as ca
import pytest

from ftsmc.runtime.bench import operations
from ftsmc.runtime.bench.harness import codegen_c
from ftsmc.runtime.build import BuildError


def _small():
    """x0 x1 + sin x0 - cos x1, sqrt(x1) / x0, tanh x0: counted by hand below."""
    x = ca.SX.sym("x", 2)
    return ca.Function("small", [x], [ca.vertcat(x[0] * x[1] + ca.sin(x[0]) - ca.cos(x[1]),
                                                 ca.sqrt(x[1]) / x[0], ca.tanh(x[0]))])


def test_counts_by_kind_match_a_hand_count():
    c = operations.operation_counts(_small())
    # inputs x0, x1 and three outputs: 5 data moves; mul, add, sub; div; sqrt; sin, cos; tanh
    assert c == {"n_instructions": 13, "muladd": 3, "div": 1, "sqrt": 1, "trig": 2, "other": 1, "data": 5,
                 "arithmetic": 8}


def test_constants_and_shared_terms_counted_once():
    x = ca.SX.sym("x")
    s = ca.sin(x)
    c = operations.operation_counts(ca.Function("f", [x], [s * s + 2.5 * s]))
    assert (c["trig"], c["muladd"], c["data"]) == (1, 3, 3)           # one sin; mul, mul, add; x, 2.5, output


def test_refuses_a_function_that_is_not_sx():
    x = ca.MX.sym("x")
    with pytest.raises(ValueError, match="must be an SX Function"):
        operations.operation_counts(ca.Function("m", [x], [x * 2]))


def test_code_size_grows_with_the_operations(tmp_path):
    x = ca.SX.sym("x", 4)
    small = codegen_c(ca.Function("tiny", [x], [x[0] + x[1]]), tmp_path / "a")
    y = x
    for _ in range(40):
        y = ca.vertcat(y[1] * y[2] + y[3], y[2] / y[0], y[3] - y[0] * y[1], y[0] + y[1] * y[3])
    big = codegen_c(ca.Function("big", [x], [y]), tmp_path / "b")
    a, b = operations.code_size(small), operations.code_size(big)
    assert 0 < a["text"] < b["text"]


def test_code_size_says_when_it_does_not_compile(tmp_path):
    bad = tmp_path / "bad.c"
    bad.write_text("int f( {")
    with pytest.raises(BuildError, match="compiling .*bad.c failed"):
        operations.code_size(bad)


def test_shipped_robots_are_counted_and_reported():
    ops = operations.bench_operations(kinds=("baked_forward", "baked_inverse"))
    for r in ("ur5", "panda"):
        for kind in ("baked_forward", "baked_inverse"):
            c = ops[r][kind]
            assert c["arithmetic"] == sum(c[k] for k in ("muladd", "div", "sqrt", "trig", "other"))
            assert c["code"]["text"] > 0
        assert ops[r]["baked_inverse"]["div"] == 0 < ops[r]["baked_forward"]["div"]   # RNEA divides by nothing
    text = "\n".join(operations.section(ops))
    assert "## 9. Operation counts" in text and text.count("| ur5 |") == 2


def _critical_path(f: ca.Function) -> int:
    """The longest chain of dependent operations of an SX Function (inputs and constants: 0)."""
    depth, best = {}, 0
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        if op == ca.OP_OUTPUT:
            continue
        d = 0 if op in (ca.OP_INPUT, ca.OP_CONST) else \
            1 + max([depth.get(i, 0) for i in f.instruction_input(k) if i >= 0] or [0])
        for o in f.instruction_output(k):
            depth[o] = d
        best = max(best, d)
    return best


def test_a_sum_adds_its_latest_term_last():
    """derive.bridge folds a sum in the order its terms are ready: a term behind a chain of k
    operations, added to four inputs, leaves a critical path of k + 1 (not k + 4), whichever
    place SymPy's canonical order gives it; the value is the sum."""
    import sympy as sp

    from ftsmc.derive.bridge import to_casadi
    from ftsmc.derive.program import Program
    from ftsmc.derive.spec import FunctionSpec, Port
    x = sp.symbols("x0:5", real=True)
    for name in ("a_first", "z_last"):                  # the chain's symbol sorts before / after the x's
        prog = Program(prefix=name)
        y = x[0]
        for k in range(6):
            y = prog.let(y * x[1 + k % 4] + 1)           # 2 operations per step: a chain of 12
        total = x[1] + x[2] + x[3] + x[4] + y
        f = to_casadi(FunctionSpec("f", "", (Port("x", x),), (("s", sp.Matrix([total])),), defs=tuple(prog.defs)))
        assert _critical_path(f) == 13, (name, _critical_path(f))
        v = [0.3, -1.1, 0.7, 2.0, -0.4]
        want = v[0]
        for k in range(6):
            want = want * v[1 + k % 4] + 1
        assert abs(float(f(v)) - (want + sum(v[1:]))) < 1e-12
