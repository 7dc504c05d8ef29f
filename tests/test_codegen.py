"""Generated C: compiles warning-free, agrees with CasADi and with SymPy lambdify, float is float."""
import re
import subprocess

import casadi as ca
import numpy as np
import pytest

from ftsmc.runtime.build import CFunction, generated_dir, manifest

FUNCS = sorted(manifest()["functions"])
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror"]
FLOAT_FLAGS = FLAGS + ["-Wdouble-promotion", "-Wfloat-conversion"]
DOUBLE_MATH = ("sin", "cos", "tan", "atan", "tanh", "exp", "log", "sqrt", "pow", "fabs", "fmax", "fmin")


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("name", FUNCS)
def test_compiles_warning_free(name, precision, tmp_path):
    files = manifest()["functions"][name]["files"][precision]
    flags = FLOAT_FLAGS if precision == "float" else FLAGS
    obj = tmp_path / "f.o"
    proc = subprocess.run(["gcc", *flags, "-c", str(generated_dir() / files["c"]), "-o", str(obj)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    if precision == "float":
        undefined = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True).stdout.split()
        assert not [s for s in undefined if s in DOUBLE_MATH], f"double math in float build: {undefined}"


def _scale(a):
    return max(1.0, float(np.max(np.abs(a)))) if a.size else 1.0


@pytest.mark.parametrize("name", FUNCS)
def test_c_agrees_with_casadi_and_lambdify(name, specs, reference, inputs):
    entry = manifest()["functions"][name]
    c64, c32 = CFunction(name), CFunction(name, "float")
    fca = ca.Function.load(str(generated_dir() / entry["files"]["casadi"]["path"]))
    ref = reference(specs[name])
    rng = np.random.default_rng(12345)
    for _ in range(10):
        args = inputs(entry, rng)
        got, got32 = c64(*args), c32(*args)
        res = fca(*args)
        want_ca = [np.asarray(v.full()) for v in (res if isinstance(res, (list, tuple)) else [res])]
        want_sp = ref(*args)
        for k, (g, a, b, g32) in enumerate(zip(got, want_ca, want_sp, got32)):
            assert np.all(np.isfinite(g)), f"{name} output {k} not finite"
            tol = 1e-12 * _scale(b)
            np.testing.assert_allclose(g, a.reshape(g.shape), rtol=1e-12, atol=tol, err_msg=f"{name}[{k}] vs CasADi")
            np.testing.assert_allclose(g, np.reshape(b, g.shape), rtol=1e-12, atol=tol, err_msg=f"{name}[{k}] vs SymPy")
            np.testing.assert_allclose(g32, g, rtol=1e-5, atol=1e-5 * _scale(g), err_msg=f"{name}[{k}] float")


def test_float_source_uses_float_math_and_literals():
    for name in FUNCS:
        text = (generated_dir() / manifest()["functions"][name]["files"]["float"]["c"]).read_text()
        body = text[text.index("static int casadi_f0"):]
        assert not re.search(r"(?<![\w.])(" + "|".join(DOUBLE_MATH) + r")\(", body), name
        assert not re.search(r"(?<![\w.])\d+\.\d*(e[+-]?\d+)?(?![\w.f])", body), name


def test_manifest_records_contract():
    m = manifest()
    assert m["versions"] == {"casadi": ca.__version__, "sympy": __import__("sympy").__version__}
    step = m["functions"]["arm2pm_proposed_step"]
    assert [p["name"] for p in step["inputs"]] == ["q", "dq", "qd", "dqd", "ddqd", "x", "p", "tau_max"]
    assert [p["name"] for p in step["outputs"]] == ["tau", "x_next", "s", "D_hat", "tau_cmd"]
    assert step["inputs"][-1]["entries"] == ["tau_max1", "tau_max2"]
    p = step["inputs"][6]["entries"]
    assert p[:5] == ["m1", "m2", "l1", "l2", "g"] and p[-1] == "h"
    assert p[5:13] == ["lam1", "lam2", "a", "b", "kap1", "kap2", "nu1", "nu2"]
    assert p[13:18] == ["k1", "k2", "k3", "k4", "k5"]
    assert p[18:27] == ["tau_f", "beta_a", "upsilon_a", "rho0", "rho1", "rho2", "c1", "c2", "k3_min"]
    fwd = m["functions"]["arm3dm_dynamics_forward"]
    assert fwd["inputs"][3]["entries"][:3] == ["m1", "m2", "m3"]
    assert "r1" in fwd["inputs"][3]["entries"] and "I3" in fwd["inputs"][3]["entries"]
    assert fwd["inputs"][4]["entries"] == ["Fc1", "Fc2", "Fc3", "vs", "Fv1", "Fv2", "Fv3"]
    import hashlib
    for name, e in m["functions"].items():
        if any(o["shape"][0] * o["shape"][1] for o in e["outputs"]):
            assert e["n_instructions"] > 0, name
        for prec in ("double", "float"):
            for kind in ("c", "h"):
                data = (generated_dir() / e["files"][prec][kind]).read_bytes()
                assert hashlib.sha256(data).hexdigest() == e["files"][prec]["sha256"][kind]


@pytest.mark.parametrize("order", ["root", "tip"])
@pytest.mark.parametrize("n", [1, 2, 5, 7])
def test_ldl_solve_and_inverse_against_numpy(n, order):
    """The bridge's LDL^T (root) and L^T D L (tip) solves and their mirrored inverses (dforward's
    dq''/dtau = N^-1) against NumPy's LAPACK on random symmetric positive definite matrices; the
    factors multiply back to the matrix in the order named (L unit lower triangular, D > 0)."""
    from ftsmc.derive.bridge import _ldl, ldl_inverse, ldl_solve
    rng = np.random.default_rng(n)
    A, b = ca.SX.sym("A", n, n), ca.SX.sym("b", n, 3)
    L, D = _ldl(A, order)
    Lm = ca.SX.eye(n)
    for i in range(n):
        for j in range(i):
            Lm[i, j] = L[i][j]
    f = ca.Function("f", [A, b], [ldl_solve(A, b, order), ldl_inverse(A, order), Lm, ca.vertcat(*D)])
    for _ in range(5):
        M = rng.normal(size=(n, n))
        M = M @ M.T + n * np.eye(n)
        rhs = rng.normal(size=(n, 3))
        x, inv, Lf, d = (np.array(v) for v in f(M, rhs))
        np.testing.assert_allclose(x, np.linalg.solve(M, rhs), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(inv, np.linalg.inv(M), rtol=1e-12, atol=1e-12)
        assert np.array_equal(inv, inv.T)
        product = Lf @ np.diag(d[:, 0]) @ Lf.T if order == "root" else Lf.T @ np.diag(d[:, 0]) @ Lf
        np.testing.assert_allclose(product, M, rtol=1e-12, atol=1e-12)
        assert np.all(d > 0) and np.array_equal(np.tril(Lf), Lf)


def test_solve_order_is_checked():
    import sympy as sp

    from ftsmc.derive.spec import Solve
    with pytest.raises(ValueError, match="order must be 'root' or 'tip'"):
        Solve(sp.eye(2), sp.ones(2, 1), symmetric=True, order="leaf")
    with pytest.raises(ValueError, match="needs symmetric=True"):
        Solve(sp.eye(2), sp.ones(2, 1), order="tip")
