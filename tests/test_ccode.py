"""runtime.ccode: the C emitter's rewrites keep the numbers and remove what they promise to."""
import ctypes

import casadi as ca
import numpy as np

from ftsmc.runtime.build import build_shared
from ftsmc.runtime.ccode import generate, single_precision, specialize_powers


def _function():
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 4)
    y = ca.sign(x) * ca.fabs(x) ** p[0] + ca.fabs(x) ** p[1] + x ** p[2] + ca.fabs(x) ** p[3]
    f = ca.Function("f", [x, p], [y], ["x", "p"], ["y"])
    return ca.Function("g", [x], [f(x, ca.DM([1.5, 2.5, 2.0, 0.6]))], ["x"], ["y"])   # p folded in


def test_specialize_powers_keeps_values_and_drops_half_integer_pows():
    f = _function()
    g = specialize_powers(f)
    for x in (np.array([0.3, -2.0, 0.0]), np.array([1e-8, 5.0, -0.7])):
        np.testing.assert_allclose(np.asarray(g(x)).ravel(), np.asarray(f(x)).ravel(), rtol=1e-14, atol=0)
    c_before, _ = generate(f, "double", "")
    c_after, _ = generate(g, "double", "")
    body = lambda c: c[c.index("static int casadi_f0"):]
    assert body(c_before).count("pow(") == 9           # 1.5, 2.5 and 0.6 on each of 3 entries
    assert body(c_after).count("pow(") == 3            # only the 0.6 powers remain
    assert body(c_after).count("sqrt(") == 3           # one per entry, shared by the 1.5 and 2.5 powers


def test_single_precision_renames_math_and_literals():
    text = "a=pow(b,2.5000000000000000e+00); c=sqrt(d)*2.; e=casadi_fabs(f); g1=atan(h);"
    assert single_precision(text) == "a=powf(b,2.5000000000000000e+00f); c=sqrtf(d)*2.f; e=casadi_fabs(f); g1=atanf(h);"


def test_inputs_are_read_without_a_branch_per_entry_and_null_still_reads_zeros(tmp_path):
    x, y = ca.SX.sym("x", 2), ca.SX.sym("y", 3)
    out = ca.vertcat(ca.sin(x[0]) * ca.cos(x[0]) + y[2], x[1] * y[0] - y[1])
    f = ca.Function("ftsmc_rw", [x, y], [out], ["x", "y"], ["out"], {"cse": True})
    c, h = generate(f, "double", "")
    body = c[c.index("static int casadi_f0"):]
    assert "]? arg[" not in body                                  # CasADi's per-read test is gone
    assert body.count("in0[") == 2 and body.count("in1[") == 3    # every entry read once, by pointer
    (tmp_path / "ftsmc_rw.c").write_text(c)
    (tmp_path / "ftsmc_rw.h").write_text(h)
    lib = ctypes.CDLL(str(build_shared([tmp_path / "ftsmc_rw.c"], [tmp_path], tag="ccode-rw")))
    dp = ctypes.POINTER(ctypes.c_double)
    lib.ftsmc_rw.argtypes = [ctypes.POINTER(dp), ctypes.POINTER(dp), ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
    xv, yv = np.array([0.7, -1.3]), np.array([2.0, 0.5, -0.25])
    for given, ref in ((yv, yv), (None, np.zeros(3))):            # a NULL input reads as zeros
        res = np.zeros(2)
        arg = (dp * 2)(xv.ctypes.data_as(dp), given.ctypes.data_as(dp) if given is not None else None)
        assert lib.ftsmc_rw(arg, (dp * 1)(res.ctypes.data_as(dp)), None, None, 0) == 0
        np.testing.assert_allclose(res, np.asarray(f(xv, ref)).ravel(), rtol=1e-15, atol=0)
